"""Automatic initialisation alone: accuracy and time on the first frame of each clip.

The sessions are those of the tracking benchmark (``bench_tracking.py``): each clip of
../shared/data/mocap (``--set wide``: mocap/wide) rendered on humaneva4 at 60 Hz with its
index as the subject's shape seed and the noise seed, for each ``--noise`` preset; only
their first frames are rendered (3 frames), since the initialiser reads only the first.
For each session the default initialisation (``pfmocap init``'s: four starts, the
polish) runs, and the table gives the height error (mm), the first pose's MPJPE against
the truth (mm) and the seconds, then the means per noise preset and the median time.
Each session's initialisation runs after a warm-up (numba compiled), in this process.

    python benchmarks/bench_init.py                      # 7 clips × clean, realistic: ~12 min
    python benchmarks/bench_init.py --noise realistic --clips 131_01.bvh 01_01.bvh
    python benchmarks/bench_init.py --reuse /tmp/init-sessions   # keep the renders
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from pfmocap.body import load_body_model
from pfmocap.evaluate import motion_errors
from pfmocap.tracking.init import POLISH, STARTS, initialise
from sessions import rendered_session

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"
RENDERED_FRAMES = 3


def session_for(clip: Path, k: int, noise: str, folder: Path, keypoints: bool):
    """The clip's first frames rendered as the tracking benchmark renders its session k
    (reused where ``folder`` has it), with its 2D keypoints if asked."""
    return rendered_session(clip, folder / f"{clip.stem}-{noise}", slice(0, RENDERED_FRAMES),
                            seed=k, noise=noise, keypoints=keypoints)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", default="benchmark", choices=["benchmark", "wide"])
    parser.add_argument("--clips", nargs="*", default=None)
    parser.add_argument("--noise", nargs="+", default=["clean", "realistic"])
    parser.add_argument("--cues", default="silhouettes", choices=["silhouettes", "keypoints"])
    parser.add_argument("--starts", type=int, default=STARTS)
    parser.add_argument("--polish", type=int, default=POLISH)
    parser.add_argument("--reuse", type=Path, default=None,
                        help="a folder to keep the rendered sessions in (and reuse)")
    args = parser.parse_args()
    folder = MOCAP / "wide" if args.set == "wide" else MOCAP
    clips = [c for c in sorted(folder.glob("*.bvh")) if not args.clips or c.name in args.clips]
    sessions_folder = args.reuse or Path(tempfile.mkdtemp())
    model = load_body_model("pca")
    keypoints = args.cues == "keypoints"
    work = [(clip, k, noise) for k, clip in enumerate(clips) for noise in args.noise]
    sessions = [session_for(clip, k, noise, sessions_folder, keypoints)
                for clip, k, noise in work]
    # the kernels compiled (or read from numba's cache) before any session is timed
    initialise(sessions[0], model, starts=1, polish=0, progress=False, keypoints=keypoints)
    print(f"initialisation ({args.starts} starts, polish {args.polish}, {args.cues}) on the "
          f"first frame, humaneva4 at 60 Hz\n")
    print("| clip | noise | height error (mm) | first pose MPJPE (mm) | seconds |")
    print("|---|---|---:|---:|---:|")
    rows = []
    for (clip, k, noise), session in zip(work, sessions, strict=True):
        truth = session.truth
        started = time.perf_counter()
        subject = initialise(session, model, frames=[0], seed=k, progress=False,
                             starts=args.starts, polish=args.polish, keypoints=keypoints)
        seconds = time.perf_counter() - started
        height = 1000 * abs(subject.measurements["height"]
                            - model.measurements(truth["shape"])["height"])
        first = model.skeleton_for(subject.shape).joint_positions(subject.initial_state[None])
        mpjpe = motion_errors(first, truth["positions"][:1],
                              model.skeleton.joint_names)["mpjpe_mm"]
        rows.append((noise, height, mpjpe, seconds))
        print(f"| {clip.stem} | {noise} | {height:.1f} | {mpjpe:.1f} | {seconds:.1f} |",
              flush=True)
    print("\n| noise | sessions | height error (mm) | first pose MPJPE (mm) | worst first pose "
          "(mm) | median seconds |")
    print("|---|---:|---:|---:|---:|---:|")
    for noise in args.noise:
        chosen = np.array([r[1:] for r in rows if r[0] == noise])
        print(f"| {noise} | {len(chosen)} | {chosen[:, 0].mean():.1f} | {chosen[:, 1].mean():.1f} "
              f"| {chosen[:, 1].max():.1f} | {statistics.median(chosen[:, 2]):.1f} |")


if __name__ == "__main__":
    main()
