"""Speed on real footage at full resolution: Pose2Sim's demo (four 1080 × 1920 phones),
its per-frame costs one by one, initialisation and tracking, each camera at its own
extra pyramid levels (resolution independence) and, with ``--compare``, at none (every
camera's pyramids at the tuned levels themselves, as before), run interleaved.

    .venv/bin/python benchmarks/bench_real_footage.py [--session DIR] [--frames 0:20]
        [--repeats 3] [--compare] [--work /tmp/real-footage-bench]

Without ``--session`` the demo's frames 0:30 are imported into ``--work`` with the
segmenter's masks (once; about 30 s). Rows: reading a frame (the four videos' pictures
and mask PNGs), the likelihood's maps of a frame at the tracking and refinement levels
(pyramids, Canny's edges, distance maps), 800 poses scored at each level, ``pfmocap init
--starts 1 --polish 0`` and tracking ``--frames`` (default settings); medians of
``--repeats`` runs, seconds and seconds a frame (or a call).
"""

from __future__ import annotations

import argparse
import statistics
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import pfmocap.likelihood.mesh as mesh_module
import pfmocap.likelihood.silhouette_edge as silhouette_edge
from pfmocap.body import load_body_model
from pfmocap.io.recording import import_recording, parse_frame_range
from pfmocap.io.session import load_session
from pfmocap.likelihood import TRACKING_LEVEL
from pfmocap.masks import make_masks
from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood
from pfmocap.tracking.init import REFINE_LEVEL, initialise
from pfmocap.vision.observation import observe

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT.parent / "shared" / "data" / "real" / "pose2sim-demo"
IMPORTED_FRAMES = (0, 30)
POSES = 800


def demo_session(work: Path):
    """The demo's first frames imported into ``work`` with the segmenter's masks (kept)."""
    folder = work / "demo"
    if not (folder / "masks").is_dir():
        import_recording(DEMO, folder, frames=IMPORTED_FRAMES, overwrite=True)
        make_masks(load_session(folder), "segmenter", overwrite=True, progress=False)
    return load_session(folder)


@contextmanager
def extra_levels_of(mode: str):
    """``mode`` "own": each camera's extra levels from its scale (the default); "none": 0."""
    own = silhouette_edge.extra_levels
    if mode == "none":
        def none(cameras, point=None):
            return (0,) * len(cameras)

        silhouette_edge.extra_levels = mesh_module.extra_levels = none
    try:
        yield
    finally:
        silhouette_edge.extra_levels = mesh_module.extra_levels = own


def seconds(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def measure(session, frames: range, mode: str, subject: list,
            whole: bool = True) -> dict[str, tuple[int, float]]:
    """Each row's (count, seconds) of one run in ``mode`` (``whole``: init and track too);
    ``subject`` (a list) holds the subject the first init found, which every track starts
    from."""
    model = load_body_model("pca")
    out: dict[str, tuple[int, float]] = {}
    with extra_levels_of(mode):
        n = len(frames)
        out["read a frame (4 pictures, 4 mask PNGs)"] = (
            n, seconds(lambda: [observe(session, t) for t in frames]))
        observations = [observe(session, t) for t in frames]
        shape = subject[0].shape if subject else model.default_shape()
        coarse = tracking_likelihood(model, shape, session.cameras, TRACKING_LEVEL)
        fine = coarse.at_level(REFINE_LEVEL)
        out["maps of a frame (pyramids, edges, distances)"] = (
            n, seconds(lambda: [(coarse.maps(o), fine.maps(o)) for o in observations]))
        state = subject[0].initial_state if subject else \
            coarse.skeleton.rest_state()
        rng = np.random.default_rng(0)
        poses = coarse.skeleton.layout.clip(state + rng.normal(0.0, 0.02,
                                                               (POSES, len(state))))
        for name, likelihood in ((f"{POSES} poses scored, tracking level", coarse),
                                 (f"{POSES} poses scored, refinement level", fine)):
            likelihood.log_likelihood(poses[:2], observations[0])
            out[name] = (5, seconds(lambda lk=likelihood: [
                lk.log_likelihood(poses, observations[0]) for _ in range(5)]))
        if not whole:
            return out
        started = time.perf_counter()
        found = initialise(session, model, frames=[frames[0]], starts=1, polish=0,
                           progress=False)
        out["init --starts 1 --polish 0"] = (1, time.perf_counter() - started)
        if not subject:
            subject.append(found)
        tracker = Tracker(model, subject[0].shape,
                          tracking_likelihood(model, subject[0].shape, session.cameras),
                          TrackerSettings())
        started = time.perf_counter()
        tracker.track(session, subject[0].initial_state, frames, progress=False)
        out[f"track {n} frames"] = (n, time.perf_counter() - started)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--session", default=None, help="a session (default: the demo's)")
    parser.add_argument("--frames", default="0:20", help="frames A:B to track (0:20)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--compare", action="store_true",
                        help="also without extra levels (the tuned levels at full size)")
    parser.add_argument("--work", default="/tmp/real-footage-bench")
    args = parser.parse_args()
    session = load_session(args.session) if args.session else demo_session(Path(args.work))
    first, last = parse_frame_range(args.frames)
    frames = range(first, session.n_frames if last is None else last)
    print(f"{session.path}: {len(session.cameras)} cameras "
          f"({', '.join(f'{w}×{h}' for w, h in (c.size for c in session.cameras))}); "
          f"pixels a metre where they look "
          f"{np.round(silhouette_edge.pixels_per_metre(session.cameras)).astype(int).tolist()}"
          f" against the reference's {silhouette_edge.REFERENCE_PIXELS_PER_METRE:.0f}: "
          f"extra levels {silhouette_edge.extra_levels(session.cameras)}")
    modes = ["own", "none"] if args.compare else ["own"]
    subject: list = []
    runs: dict[str, list[dict]] = {mode: [] for mode in modes}
    for mode in modes:  # warm-up: numba's caches, OpenCV
        measure(session, frames[:2], mode, [], whole=False)
    for _ in range(args.repeats):
        for mode in modes:  # interleaved, so that a busy machine slows both alike
            runs[mode].append(measure(session, frames, mode, subject))
    print(f"\n| extra levels | what | how many | seconds (median of {args.repeats}) "
          f"| per item |")
    print("|---|---|---:|---:|---:|")
    for mode in modes:
        for row in runs[mode][0]:
            count = runs[mode][0][row][0]
            total = statistics.median(run[row][1] for run in runs[mode])
            print(f"| {'own' if mode == 'own' else '0'} | {row} | {count} | {total:.2f} "
                  f"| {total / count:.3f} |")


if __name__ == "__main__":
    main()
