"""How a tracked frame's time grows with the work: particles, cameras and image size.

One motion (CMU 131_01 from its start, 60 Hz, ``realistic`` noise, silhouettes and edges
with the default tracker, from the true first pose and shape) is rendered three ways and
tracked:

* particles 250 → 4,000 on humaneva4 (4 cameras, 656 × 490);
* cameras 2, 4, 8 of ring8 (640 × 480), the default particles;
* image size 656 × 490 against 1080 × 1920 (humaneva4's corners, portrait HD phones), the
  default particles: the likelihood compares each camera at the level where the subject is as
  many pixels as on humaneva4 (``extra_levels``), so what grows is building each frame's
  observation (decoding, the pyramids, Canny, distance maps).

Each point is the median seconds a frame over ``--rounds`` runs of ``--frames`` frames
(after two frames that compile and warm); the table gives them with the seconds per
unit of work, and each axis's slope on a log-log scale (1: linear). A plot of the three
goes to ``--plot``.

    python benchmarks/bench_scaling.py                    # ~10 min
    python benchmarks/bench_scaling.py --frames 5 --rounds 1 --plot /tmp/scaling.png
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from pfmocap.body import load_body_model
from pfmocap.checks import session_without
from pfmocap.geometry.rigs import RIG_LAYOUTS
from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood
from sessions import clip_frames, rendered_session

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"
CLIP = MOCAP / "131_01.bvh"
PARTICLES = (250, 500, 1000, 2000, 4000)
DEFAULT_PARTICLES = TrackerSettings().n_particles
CAMERAS = (2, 4, 8)
#: humaneva4's corners with portrait full-HD phones (9:16), as the Pose2Sim demo's
RIG_LAYOUTS.setdefault("humaneva4-hd", dict(RIG_LAYOUTS["humaneva4"], size=(1080, 1920)))


def seconds_a_frame(session, n_particles: int, frames: int, rounds: int) -> float:
    """Median seconds a frame of the default tracker with ``n_particles`` (silhouettes),
    over ``rounds`` runs of ``frames`` frames after two warm-up frames."""
    model = load_body_model("pca")
    truth = session.truth
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras,
                                     keypoints=False)
    tracker = Tracker(model, truth["shape"], likelihood,
                      TrackerSettings(n_particles=n_particles, keypoints=False))
    tracker.track(session, truth["states"][0], frames=range(2), progress=False)
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        tracker.track(session, truth["states"][0], frames=range(frames), progress=False)
        times.append((time.perf_counter() - started) / frames)
    return statistics.median(times)


def rendered(rig: str, folder: Path, frames: int):
    """``frames`` frames at 60 Hz of the clip on ``rig`` (reused where ``folder`` has them)."""
    out = folder / rig
    session = rendered_session(CLIP, out, clip_frames(CLIP, frames / 60.0), rig=rig)
    if session.n_frames < frames:
        raise SystemExit(f"{out} has {session.n_frames} frames, {frames} needed: remove it")
    return session


def slope(work: list[float], seconds: list[float]) -> float:
    """The exponent of seconds ∝ work^k, fitted on a log-log scale."""
    return float(np.polyfit(np.log(work), np.log(seconds), 1)[0])


def plot(path: Path, axes: list[tuple[str, str, list, list]]) -> None:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, panels = plt.subplots(1, len(axes), figsize=(4.2 * len(axes), 3.6))
    for panel, (title, unit, work, seconds) in zip(panels, axes, strict=True):
        panel.plot(work, seconds, "o-", color="#1f6fb4")
        panel.plot(work, np.array(work) * seconds[0] / work[0], ":", color="grey",
                   label="linear from the first")
        panel.set_xscale("log")
        panel.set_yscale("log")
        panel.set_xticks(work, [f"{w:.2f}" if w < 10 and w != int(w) else f"{w:.0f}"
                                for w in work])
        panel.minorticks_off()
        panel.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%.2g"))
        low, high = min(seconds), max(seconds)
        panel.set_yticks(sorted({*np.geomspace(low, high, 4 if high > 1.2 * low else 1)
                                .round(2)}))
        panel.set_xlabel(unit)
        panel.set_ylabel("seconds a frame")
        panel.set_title(title)
        panel.legend(fontsize=8)
    figure.tight_layout()
    partial = path.with_name(path.name + ".partial.png")
    figure.savefig(partial, dpi=110)
    partial.replace(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--plot", type=Path, default=Path("scaling.png"))
    parser.add_argument("--reuse", type=Path, default=None,
                        help="a folder to keep the rendered sessions in (and reuse)")
    args = parser.parse_args()
    folder = args.reuse or Path(tempfile.mkdtemp())
    frames = args.frames + 2
    base, ring, hd = (rendered(rig, folder, frames) for rig in ("humaneva4", "ring8",
                                                                  "humaneva4-hd"))
    rows, axes = [], []
    seconds = [seconds_a_frame(base, n, args.frames, args.rounds) for n in PARTICLES]
    rows += [("particles", "humaneva4, 4 × 656×490", n, s, f"{s / n * 1e6:.0f} µs a particle")
             for n, s in zip(PARTICLES, seconds, strict=True)]
    axes.append(("particles (4 cameras)", "particles", list(PARTICLES), seconds))
    seconds = []
    for n in CAMERAS:
        session = ring
        for camera in ring.cameras.names[n:]:
            session = session_without(session, camera)
        seconds.append(seconds_a_frame(session, DEFAULT_PARTICLES, args.frames, args.rounds))
    rows += [("cameras", f"ring8, 640×480, {DEFAULT_PARTICLES} particles", n, s,
              f"{s / n:.3f} s a camera")
             for n, s in zip(CAMERAS, seconds, strict=True)]
    axes.append((f"cameras ({DEFAULT_PARTICLES} particles)", "cameras", list(CAMERAS), seconds))
    pixels = [656 * 490, 1080 * 1920]
    seconds = [seconds_a_frame(session, DEFAULT_PARTICLES, args.frames, args.rounds)
               for session in (base, hd)]
    rows += [("image size", f"humaneva4, 4 cameras, {DEFAULT_PARTICLES} particles", size, s,
              f"{s / p * 1e6:.2f} s a megapixel")
             for size, p, s in zip(("656×490", "1080×1920"), pixels, seconds, strict=True)]
    axes.append((f"image size (4 cameras, {DEFAULT_PARTICLES} particles)", "megapixels a camera",
                 [p / 1e6 for p in pixels], seconds))
    print(f"131_01, realistic, silhouettes and edges, default tracker; medians of "
          f"{args.rounds} runs of {args.frames} frames\n")
    print("| axis | setting | value | seconds a frame | per unit |")
    print("|---|---|---:|---:|---:|")
    for axis, setting, value, s, unit in rows:
        print(f"| {axis} | {setting} | {value} | {s:.3f} | {unit} |")
    print("\nslopes on a log-log scale (1: linear in the work): "
          + ", ".join(f"{title.split(' (')[0]} {slope(work, s):.2f}"
                      for title, _, work, s in axes))
    plot(args.plot, axes)
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
