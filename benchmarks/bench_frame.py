"""Where a tracked frame's time goes, and how many millimetres each of its steps buys.

A few clips of ../shared/data/mocap (``--seconds`` from their starts at 60 Hz, ``realistic``
noise, the 2D keypoints found in the renders: the default cue) are tracked from the true
first pose and shape, with the default tracker and with one step of it taken away (or
made smaller) at a time. The first table is the default's time a frame, step by step
(the tracker's own clock: ``TrackResult.seconds``); the second, each variant's mean MPJPE
and seconds a frame against the default's — what the step costs, what it buys. The same
tracker seed everywhere; one run a variant (a different seed moves a clip by a few mm).

    python benchmarks/bench_frame.py                                # ~35 min
    python benchmarks/bench_frame.py --variants default "no refinement" --seconds 1
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from pfmocap.body import load_body_model
from pfmocap.evaluate import motion_errors
from pfmocap.tracking import STEPS, Tracker, TrackerSettings, tracking_likelihood
from sessions import clip_frames, rendered_session

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"
CLIPS = ("131_01.bvh", "01_01.bvh", "dataset-1_byebye_normal_001.bvh")
DEFAULTS = TrackerSettings()
#: each variant: the default tracker with these settings changed
VARIANTS = {
    "default": {},
    "no refinement": {"refine_evaluations": 0},
    "refinement 1,000": {"refine_evaluations": 1000},
    "refinement at level 2": {"refine_level": 2},
    "refinement 1,500 in 24s": {"refine_evaluations": 1500, "refine_population": 24},
    "refinement 2,000 in 24s": {"refine_evaluations": 2000, "refine_population": 24},
    "refinement 1,000 in 16s": {"refine_evaluations": 1000, "refine_population": 16},
    "refinement 1,500 in 16s": {"refine_evaluations": 1500, "refine_population": 16},
    "3 coupling layers": {"coupling_layers": 3},
    "no exploration": {"explore": 0.0},
    "no arm recovery": {"recover_arms": False},
    "no foot recovery": {"recover_feet": False},
    "no heading check": {"heading_check": 0},
    "no centroid following": {"follow_centroid": False},
    "800 particles": {"n_particles": 800},
    "800 particles, 3 coupling layers": {"n_particles": 800, "coupling_layers": 3},
    "3 layers": {"n_layers": 3},
    "rings of 3 stations": {"ring_stations": 3},
}


def rendered(clip: Path, k: int, seconds: float, folder: Path):
    """The clip's session (as the tracking benchmark renders its clip k), with keypoints."""
    return rendered_session(clip, folder / clip.stem, clip_frames(clip, seconds), seed=k,
                            keypoints=True)


def run(session, model, changes: dict) -> tuple[float, float, dict]:
    """(MPJPE mm, seconds a frame, seconds a frame by step) of one tracked session;
    ``changes``: of the tracker's settings, and ``ring_stations`` those of the likelihood's
    ring chain."""
    truth = session.truth
    changes = dict(changes)
    stations = changes.pop("ring_stations", None)
    chain = None if stations is None else model.ring_chain(truth["shape"], stations=stations)
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras, chain=chain)
    tracker = Tracker(model, truth["shape"], likelihood, TrackerSettings(**changes))
    started = time.perf_counter()
    result = tracker.track(session, truth["states"][0], progress=False)
    frames = session.n_frames
    per_frame = (time.perf_counter() - started) / frames
    error = motion_errors(result.joints, truth["positions"],
                          model.skeleton.joint_names)["mpjpe_mm"]
    return error, per_frame, {k: v / frames for k, v in result.seconds.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="+", default=list(CLIPS))
    parser.add_argument("--seconds", type=float, default=1.5)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS),
                        choices=list(VARIANTS))
    parser.add_argument("--reuse", type=Path, default=None,
                        help="a folder to keep the rendered sessions in (and reuse)")
    args = parser.parse_args()
    folder = args.reuse or Path(tempfile.mkdtemp())
    everything = sorted(MOCAP.glob("*.bvh"))
    clips = [c for c in everything if c.name in args.clips]
    sessions = [rendered(clip, everything.index(clip), args.seconds, folder) for clip in clips]
    model = load_body_model("pca")
    run(sessions[0], model, {"n_particles": 20, "refine_evaluations": 48})  # numba warm
    results = {}
    for name in ["default"] + [v for v in args.variants if v != "default"]:
        results[name] = [run(session, model, VARIANTS[name]) for session in sessions]
        errors = ", ".join(f"{clip.stem} {r[0]:.1f}" for clip, r in zip(clips, results[name],
                                                                        strict=True))
        print(f"{name}: {errors}", flush=True)
    frames = sum(s.n_frames for s in sessions)
    default = results["default"]
    steps = {step: np.mean([r[2][step] for r in default]) for step in STEPS}
    total = np.mean([r[1] for r in default])
    print(f"\n{len(clips)} clips × {args.seconds:g} s at 60 Hz ({frames} frames), realistic, "
          f"keypoints, from the true start; the default tracker ({DEFAULTS.n_particles} "
          f"particles × {DEFAULTS.n_layers} layers, refinement {DEFAULTS.refine_evaluations})"
          f": {total:.3f} s a frame\n")
    print("| step | seconds a frame | share |")
    print("|---|---:|---:|")
    for step, seconds in steps.items():
        print(f"| {step} | {seconds:.3f} | {100 * seconds / total:.0f} % |")
    print(f"| (the loop itself) | {total - sum(steps.values()):.3f} | |")
    base_error = np.mean([r[0] for r in default])
    print("\n| variant | MPJPE (mm) | against the default (mm) | seconds a frame | against "
          "the default (s) |")
    print("|---|---:|---:|---:|---:|")
    for name, rows in results.items():
        error, seconds = np.mean([r[0] for r in rows]), np.mean([r[1] for r in rows])
        print(f"| {name} | {error:.1f} | {error - base_error:+.1f} | {seconds:.3f} "
              f"| {seconds - total:+.3f} |")


if __name__ == "__main__":
    main()
