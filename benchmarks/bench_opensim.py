"""pfmocap opensim on synthetic takes: OpenSim's IK of tracked motions against the
truth's.

Renders each take (CMU clips shipped or in ``../shared/data/mocap``, ``--seconds`` at
60 Hz, realistic noise), tracks it from the true first pose with the true shape (the
default tracker at ``--particles``, with the 2D keypoints MediaPipe finds in the renders
unless ``--cues silhouettes``; initialisation is not what is measured here), then
runs ``pipeline.opensim`` on the tracked result with the session, which runs the truth's
motion too. Prints a table: the take, its frames and MPJPE, the IK's seconds, OpenSim's
marker RMS (median over frames) for the tracked motion and the truth's, and the RMS
difference of the hip, knee and elbow flexions from the truth's IK — next to what the
tracked joint centres' flexions differ from the truth's (what the IK can at best give).

    make bench-opensim     # or: python benchmarks/bench_opensim.py --clips 131_03.bvh
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CLIPS = {"131_01.bvh": slice(480, 1440), "131_03.bvh": slice(0, 960),
         "01_01.bvh": slice(0, 960)}


def clip_path(name: str) -> Path:
    for folder in (ROOT.parent / "shared" / "data" / "mocap", ROOT / "tests" / "data" /
                   "shared" / "mocap"):
        if (folder / name).is_file():
            return folder / name
    raise SystemExit(f"{name}: not in ../shared/data/mocap nor tests/data/shared/mocap")


def run_take(name: str, work: Path, seconds: float, particles: int,
             keypoints: bool) -> dict:
    from pfmocap import pipeline
    from pfmocap.body import load_body_model
    from pfmocap.body.markers import virtual_markers
    from pfmocap.io.results import write_result
    from pfmocap.io.session import load_session
    from pfmocap.osim.kinematics import joint_centre_flexions, read_storage
    from pfmocap.synth.generate import synthesise
    from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood
    from pfmocap.vision.keypoints import FILE_NAME as KEYPOINTS
    from pfmocap.vision.keypoints import detect_keypoints

    clip_frames = CLIPS[name]
    stop = clip_frames.start + int(round(seconds * 120))
    session = load_session(synthesise(clip_path(name), work / f"{name}.session",
                                      frames=slice(clip_frames.start, stop), fps=60,
                                      noise="realistic", progress=False))
    truth = session.truth
    if keypoints:
        detect_keypoints(session, progress=False).write(session.path / KEYPOINTS)
        session.forget_keypoints()
    model = load_body_model(str(truth["model"]))
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras)
    settings = TrackerSettings(strategy="hierarchical", n_particles=particles,
                               keypoints=keypoints)
    result = Tracker(model, truth["shape"], likelihood, settings).track(
        session, truth["states"][0], progress=False)
    skeleton = model.skeleton_for(truth["shape"])
    path = write_result(work / f"{name}.result", result, truth["shape"],
                        skeleton.joint_names, "pca", {"fps": session.fps})
    started = time.perf_counter()
    summary = pipeline.opensim(path, work / f"{name}.osim", session.path)
    seconds_ik = time.perf_counter() - started  # the tracked motion's and the truth's
    errors = np.linalg.norm(result.joints - truth["positions"][:len(result.joints)], axis=-1)
    ours = joint_centre_flexions(virtual_markers(model, truth["shape"], result.states))
    true_states = truth["states"][:len(result.states)]
    theirs = joint_centre_flexions(virtual_markers(model, truth["shape"], true_states))
    by_hand = {k: float(np.sqrt(np.mean((ours[k] - theirs[k]) ** 2))) for k in ours}
    truth_rms = read_storage(work / f"{name}.osim" / "truth" / "ik_marker_errors.sto")
    return {"take": name, "frames": len(result.states), "mpjpe_mm": errors.mean() * 1000,
            "ik_s": seconds_ik, "rms_mm": summary["marker_rms_mm_median"],
            "truth_rms_mm": float(np.median(truth_rms["marker_error_RMS"]) * 1000),
            "ik_deg": summary["against_truth_deg"], "by_hand_deg": by_hand}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="+", default=list(CLIPS), choices=list(CLIPS))
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--particles", type=int, default=300)
    parser.add_argument("--cues", choices=["silhouettes", "keypoints"], default="keypoints",
                        help="track with the 2D keypoints found in the renders (default), "
                             "or silhouettes and edges alone")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-opensim-"))
    print("| take | frames | MPJPE (mm) | IK, both (s) | marker RMS tracked / truth (mm) "
          "| knee l/r (°) | elbow l/r (°) | hip l/r (°) | mean (°) | joint centres' knee "
          "l/r, elbow l/r (°) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in args.clips:
        row = run_take(name, work, args.seconds, args.particles, args.cues == "keypoints")
        ik, hand = row["ik_deg"], row["by_hand_deg"]
        print(f"| {row['take']} | {row['frames']} | {row['mpjpe_mm']:.1f} | {row['ik_s']:.1f} "
              f"| {row['rms_mm']:.1f} / {row['truth_rms_mm']:.1f} "
              f"| {ik['knee_angle_l']:.1f} / {ik['knee_angle_r']:.1f} "
              f"| {ik['elbow_flex_l']:.1f} / {ik['elbow_flex_r']:.1f} "
              f"| {ik['hip_flexion_l']:.1f} / {ik['hip_flexion_r']:.1f} | {ik['mean']:.1f} "
              f"| {hand['knee_angle_l']:.1f} / {hand['knee_angle_r']:.1f}, "
              f"{hand['elbow_flex_l']:.1f} / {hand['elbow_flex_r']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
