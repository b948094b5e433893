"""The real demo's 100 frames tracked, checked without truth, with and without keypoints.

Imports Pose2Sim's demo footage (shipped in the package) into ``--work`` with the
segmenter's masks and keypoints, initialises and tracks all 100 frames by the CLI for
each configuration — the calibration (Qualisys's as given, or refined from the keypoints
by ``pfmocap calibration refine``), the cues (keypoints or silhouettes and edges alone),
the initialisation (quick: ``--starts 1 --polish 0``, the real demo's; or init's
defaults), ``--particles`` and the last refinement's evaluations — and prints one row
each: the tracked body's IoU with the session's masks per camera, its mean IoU with the
reference masks of the 12 reference frames (benchmarks/data/pose2sim_demo_masks, the
goal's measure), the tracked joints against the keypoints (px) and the limbs (elbows,
wrists, knees, ankles) against the joints triangulated from three or more cameras'
keypoints (mm; as joints, and as the landmarks the detector would put on them), and the
seconds a frame. What ``--work`` already holds (the session, subjects, results) is
reused, so a second run only prints; delete it to measure again.

    .venv/bin/python benchmarks/bench_demo_tracking.py [--work /tmp/demo-tracking]
        [--calibrations given refined] [--particles 300 800] [--cues keypoints silhouettes]
        [--init quick default] [--refine 3000 1000 0]
"""

from __future__ import annotations

import argparse
import itertools
import json
import shutil
from importlib import resources
from pathlib import Path

import numpy as np

from bench_masks import REFERENCE, reference_masks
from pfmocap import checks, cli
from pfmocap.body import load_body_model
from pfmocap.io.results import read_result
from pfmocap.io.session import load_session


class ReferenceMasks:
    """The session seen through the reference masks (frames that have none: no mask)."""

    def __init__(self, session) -> None:
        self.path, self.cameras, self.has_masks = session.path, session.cameras, True
        self._masks = {(f"cam{camera:02d}", frame): mask
                       for (camera, frame), mask in reference_masks(REFERENCE).items()}
        self.frames = sorted({frame for _, frame in self._masks})

    def mask(self, t: int, camera: str) -> np.ndarray | None:
        return self._masks.get((camera, t))


def _run(arguments: list[str]) -> None:
    if cli.main(arguments) != 0:
        raise SystemExit(f"`pfmocap {' '.join(arguments)}` failed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/demo-tracking"))
    parser.add_argument("--calibrations", nargs="+", default=["given", "refined"],
                        choices=["given", "refined"])
    parser.add_argument("--particles", type=int, nargs="+", default=[300])
    parser.add_argument("--cues", nargs="+", default=["keypoints", "silhouettes"],
                        choices=["keypoints", "silhouettes"])
    parser.add_argument("--init", nargs="+", default=["quick"], choices=["quick", "default"],
                        help="quick: init --starts 1 --polish 0 (the real demo's); default: "
                             "init's own starts and polish")
    parser.add_argument("--refine", type=int, nargs="+", default=[3000],
                        help="evaluations of each frame's last refinement (track --refine)")
    args = parser.parse_args()
    session_folder = args.work / "session"
    if not (session_folder / "keypoints.npz").is_file():
        footage = resources.files("pfmocap").joinpath("data", "pose2sim_demo")
        with resources.as_file(footage) as recording:
            _run(["import", str(recording), "--out", str(session_folder), "--overwrite"])
    print("| calibration | cues | init | particles | refinement | IoU cam01 / cam02 / cam03 / "
          "cam04 (mean) | IoU with the reference masks, 12 frames (min camera) | joints vs "
          "keypoints (px) | limbs vs triangulated keypoints, median (p90) mm | limbs' "
          "landmarks vs them, median (p90) mm | s a frame |")
    print("|---|---|---|---:|---:|---|---|---:|---|---|---:|")
    for calibration in args.calibrations:
        folder = session_folder
        if calibration == "refined":
            folder = args.work / "session-refined"
            if not (folder / "calibration.unrefined.toml").is_file():
                shutil.rmtree(folder, ignore_errors=True)
                shutil.copytree(session_folder, folder, symlinks=True)
                _run(["calibration", "refine", str(folder)])
        _track_and_check(args, folder, calibration)


def _track_and_check(args, session_folder: Path, calibration: str) -> None:
    session = load_session(session_folder)
    reference = ReferenceMasks(session)
    tag = "" if calibration == "given" else f"-{calibration}"
    for cue, init in itertools.product(args.cues, args.init):
        cue_options = [] if cue == "keypoints" else ["--no-keypoints"]
        quick = init == "quick"
        subject = args.work / (f"subject{tag}-{cue}.json" if quick
                               else f"subject{tag}-{cue}-init{init}.json")
        if not subject.is_file():
            _run(["init", str(session_folder), "--out", str(subject), *cue_options]
                 + (["--starts", "1", "--polish", "0"] if quick else []))
        for particles, refine in itertools.product(args.particles, args.refine):
            out = args.work / (f"result{tag}-{cue}-{particles}"
                               + ("" if refine == 3000 else f"-refine{refine}")
                               + ("" if quick else f"-init{init}"))
            if not (out / "tracking.npz").is_file():
                _run(["track", str(session_folder), "--subject", str(subject), "--particles",
                      str(particles), "--refine", str(refine), "--out", str(out), "--quiet",
                      "--overwrite", *cue_options])
            print(f"| {calibration} | {cue} | {init} | {particles} | {refine} | "
                  + _checks(out, session, reference), flush=True)


def _checks(out: Path, session, reference: ReferenceMasks) -> str:
    """The row's figures for the result in ``out``, from its IoU on."""
    saved = read_result(out)
    agreement = checks.result_agreement(saved, session)
    per_camera = [agreement.camera_summary(c)["mean"] for c in agreement.cameras]
    frames = list(saved.arrays["frames"])
    rows = [frames.index(t) for t in reference.frames if t in frames]
    against = checks.mask_agreement(reference, load_body_model("pca"), saved.arrays["shape"],
                                    saved.arrays["states"][rows], np.array(frames)[rows])
    reference_means = [against.camera_summary(c)["mean"] for c in against.cameras]
    keypoints = checks.keypoint_reprojection(saved, session)["overall"]
    triangulated = checks.keypoint_triangulation(saved, session)
    limbs, landmarks = triangulated["limbs"], triangulated["landmarks"]["limbs"]
    seconds = json.loads((out / "settings.json").read_text()).get("seconds_per_frame",
                                                                   float("nan"))
    return (" / ".join(f"{v:.3f}" for v in per_camera)
            + f" ({np.mean(per_camera):.3f}) | {np.mean(reference_means):.3f} "
            f"({min(reference_means):.3f}) | {keypoints['median_px']:.1f} | "
            f"{limbs['median_mm']:.1f} ({limbs['p90_mm']:.1f}) | "
            f"{landmarks['median_mm']:.1f} ({landmarks['p90_mm']:.1f}) | {seconds:.2f} |")


if __name__ == "__main__":
    main()
