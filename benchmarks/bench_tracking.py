"""Tracking accuracy and speed on synthetic sessions of every clip of ../shared/data/mocap.

For each clip: a stretch of ``--seconds`` from its start, rendered by ``pfmocap synth``
(humaneva4, ``--fps``, a subject shape drawn from the prior per clip), for each noise
preset; then automatic initialisation on the first frame and tracking with each
strategy. Prints one row per (clip, noise, strategy) and a summary per (noise,
strategy): mean MPJPE, its spread over the clips, frames over 100 mm, seconds per frame,
and the initialisation's height error, first-pose MPJPE and time. Several values of
``--particles`` and ``--layers`` give the curve of error against particles × layers
(every combination, from the same initialisation), ``--coupling-layers`` the worth of
the annealing layers over the coupled joints. ``--set wide`` takes the fourteen
takes of ../shared/data/mocap/wide instead (raised and waving arms, turns, backwards and
sideways walks…), ``--set all`` both. ``--cues silhouettes keypoints`` runs each session
twice: silhouettes and edges alone, and with the 2D keypoints MediaPipe's landmark model
finds in the rendered frames (``pfmocap keypoints``), initialisation included.

    make bench-tracking            # or: python benchmarks/bench_tracking.py --seconds 5 --fps 60
    python benchmarks/bench_tracking.py --seconds 1 --noise realistic --particles 100 300 600 \
        --layers 3 5 8                                   # the curve
    python benchmarks/bench_tracking.py --set wide --noise realistic \
        --cues silhouettes keypoints                     # each cue's worth
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from pfmocap.body import load_body_model
from pfmocap.evaluate import motion_errors
from pfmocap.tracking import TRACKING_LEVEL, Tracker, TrackerSettings, tracking_likelihood
from pfmocap.tracking.init import initialise
from pfmocap.tracking.smoothing import smooth_states
from sessions import clip_frames, rendered_session

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


def save_run(path: Path, result, truth: dict, subject) -> None:
    """One run's filtered states and joints beside the truth, written atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial.npz")
    np.savez_compressed(partial, states=result.states, joints=result.joints,
                        log_likelihood=result.log_likelihood, ess=result.ess,
                        truth_positions=truth["positions"], shape=subject.shape,
                        initial_state=subject.initial_state,
                        recoveries=np.array(result.recoveries, dtype=np.int64))
    partial.replace(path)


def run_cue(args, model, session, truth, k: int, clip: Path, noise: str, cue: str,
            configs: list) -> list:
    """Initialise and track one session with one cue, every configuration; the rows."""
    rows = []
    with_keypoints = cue == "keypoints"
    subject = initialise(session, model, frames=[0], progress=False, seed=k,
                         keypoints=with_keypoints)
    height_error = 1000 * abs(subject.measurements["height"]
                              - model.measurements(truth["shape"])["height"])
    first = model.skeleton_for(subject.shape).joint_positions(
        subject.initial_state[None])
    first_error = motion_errors(first, truth["positions"][:1],
                                model.skeleton.joint_names)["mpjpe_mm"]
    likelihood = tracking_likelihood(model, subject.shape, session.cameras, args.level)
    for config in configs:
        strategy, n_particles, n_layers, coupling = config
        tracker = Tracker(model, subject.shape, likelihood,
                          TrackerSettings(strategy=strategy, n_particles=n_particles,
                                          n_layers=n_layers, coupling_layers=coupling, seed=k,
                                          explore=args.explore,
                                          refine_evaluations=args.refine,
                                          keypoints=with_keypoints))
        started = time.perf_counter()
        result = tracker.track(session, subject.initial_state, progress=False)
        per_frame = (time.perf_counter() - started) / session.n_frames
        errors = motion_errors(result.joints, truth["positions"],
                               model.skeleton.joint_names)
        smoothed = motion_errors(
            tracker.skeleton.joint_positions(
                smooth_states(tracker.skeleton, result.states, session.fps)),
            truth["positions"], model.skeleton.joint_names)["mpjpe_mm"]
        if args.save is not None:
            save_run(args.save / f"{clip.stem}-{noise}-{cue}-{strategy}-{n_particles}x"
                     f"{n_layers}+{coupling}.npz", result, truth, subject)
        lost = longest_loss(result.joints, truth["positions"])
        rows.append((noise, (cue, *config), errors["mpjpe_mm"], errors["frames_over_100mm"],
                     per_frame, height_error, first_error, smoothed, lost))
        print(f"| {clip.stem} | {noise} | {cue} | {strategy} "
              f"| {n_particles} × {n_layers} + {coupling} | {errors['frames']} "
              f"| {errors['mpjpe_mm']:.1f} | {smoothed:.1f} | {errors['pa_mpjpe_mm']:.1f} "
              f"| {errors['frames_over_100mm']} | {per_frame:.2f} | {height_error:.0f} "
              f"| {first_error:.0f} | {subject.seconds:.1f} | {lost} |", flush=True)
    return rows


def longest_loss(joints: np.ndarray, truth: np.ndarray, limit: float = 0.15) -> int:
    """The longest run of consecutive frames in which one joint is over ``limit`` (m) off."""
    over = np.linalg.norm(joints - truth, axis=-1) > limit  # (T, J)
    longest = 0
    for column in over.T:
        run = 0
        for value in column:
            run = run + 1 if value else 0
            longest = max(longest, run)
    return longest


def run_clip(args, k: int, clip: Path, folder: Path, configs: list) -> list:
    """Render one clip's sessions (one a noise preset) and run every cue and
    configuration on them; the rows (printed as they come, by whichever process runs it)."""
    model = load_body_model("pca")
    rows = []
    for noise in args.noise:
        out = folder / f"{clip.stem}-{noise}"
        if not args.reuse and out.exists():
            raise SystemExit(f"{out} exists: pass --reuse to track it again, or remove it")
        session = rendered_session(clip, out, clip_frames(clip, args.seconds), seed=k,
                                   noise=noise, fps=args.fps,
                                   keypoints="keypoints" in args.cues)
        truth = session.truth
        for cue in args.cues:
            rows += run_cue(args, model, session, truth, k, clip, noise, cue, configs)
        if args.save is None:
            shutil.rmtree(out)
    return rows


def _on_dask(work: list, args) -> list:
    """run_clip of every clip as Dask tasks: on the scheduler at ``args.scheduler``, or a
    LocalCluster of ``args.workers`` processes of ``args.threads_per_worker`` numba
    threads (the machinery of ``pfmocap batch``)."""
    from distributed import Client

    from pfmocap.batch.runner import local_cluster

    cluster = None
    if args.scheduler is None:
        cluster = local_cluster(args.workers, args.threads_per_worker)
    client = Client(args.scheduler or cluster)
    try:
        futures = [client.submit(run_clip, *item, pure=False) for item in work]
        return client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--fps", type=float, default=60.0)
    parser.add_argument("--noise", nargs="+", default=["clean", "realistic"])
    parser.add_argument("--strategies", nargs="+", default=["hierarchical"])
    parser.add_argument("--particles", type=int, nargs="+",
                        default=[TrackerSettings().n_particles])
    parser.add_argument("--layers", type=int, nargs="+", default=[TrackerSettings().n_layers])
    parser.add_argument("--coupling-layers", type=int, nargs="+",
                        default=[TrackerSettings().coupling_layers],
                        help="annealing layers over the coupled joints after the partitions")
    parser.add_argument("--explore", type=float, default=TrackerSettings().explore)
    parser.add_argument("--refine", type=int, default=TrackerSettings().refine_evaluations,
                        help="evaluations of each frame's last refinement (0: none)")
    parser.add_argument("--clips", nargs="*", default=None,
                        help="clip files by name, in the chosen --set's folders")
    parser.add_argument("--set", default="benchmark", choices=["benchmark", "wide", "all"],
                        help="the benchmark's clips (../shared/data/mocap), the wide ones "
                             "(mocap/wide) or both")
    parser.add_argument("--cues", nargs="+", default=["silhouettes"],
                        choices=["silhouettes", "keypoints"],
                        help="silhouettes (and edges) alone, and/or with 2D keypoints")
    parser.add_argument("--level", type=int, default=TRACKING_LEVEL,
                        help="pyramid level of the tracking likelihood")
    parser.add_argument("--save", type=Path, default=None,
                        help="folder for each run's states, joints and truth (.npz), and "
                             "the sessions (else deleted after their runs)")
    parser.add_argument("--reuse", action="store_true",
                        help="track the sessions already under --save (same --seconds and "
                             "--fps) instead of rendering them again")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the clips as tasks on this Dask scheduler")
    parser.add_argument("--workers", type=int, default=0,
                        help="run the clips on a Dask LocalCluster of this many processes "
                             "(0: one after another here)")
    parser.add_argument("--threads-per-worker", type=int, default=1)
    args = parser.parse_args()
    folders = {"benchmark": [MOCAP], "wide": [MOCAP / "wide"],
               "all": [MOCAP, MOCAP / "wide"]}[args.set]
    clips = [c for f in folders for c in sorted(f.glob("*.bvh"))
             if not args.clips or c.name in args.clips]
    folder = args.save / "sessions" if args.save is not None else Path(tempfile.mkdtemp())
    rows = []
    configs = [(strategy, n, layers, coupling) for strategy in args.strategies
               for n in args.particles for layers in args.layers
               for coupling in args.coupling_layers]
    print("| clip | noise | cues | strategy | particles × layers + coupling | frames | MPJPE (mm) "
          "| smoothed (mm) | PA-MPJPE (mm) | >100 mm | s/frame | init height error (mm) "
          "| init first pose (mm) | init (s) | longest joint loss > 150 mm (frames) |")
    print("|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    work = [(args, k, clip, folder, configs) for k, clip in enumerate(clips)]
    if args.scheduler is None and args.workers == 0:
        for item in work:
            rows += run_clip(*item)
    else:
        rows = [row for found in _on_dask(work, args) for row in found]
    print("\n| noise | cues | strategy | particles × layers + coupling | clips | mean MPJPE (mm) "
          "| sd over clips | worst clip | frames >100 mm | s/frame | init height error (mm) "
          "| init first pose (mm) | smoothed offline (mm) | longest joint loss (frames) |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for noise in args.noise:
        for config in [(cue, *c) for cue in args.cues for c in configs]:
            chosen = np.array([r[2:] for r in rows if r[0] == noise and r[1] == config])
            if len(chosen) == 0:
                continue
            cue, strategy, n_particles, n_layers, coupling = config
            print(f"| {noise} | {cue} | {strategy} | {n_particles} × {n_layers} + {coupling} "
                  f"| {len(chosen)} "
                  f"| {chosen[:, 0].mean():.1f} "
                  f"| {chosen[:, 0].std():.1f} | {chosen[:, 0].max():.1f} "
                  f"| {int(chosen[:, 1].sum())} | {np.median(chosen[:, 2]):.2f} "
                  f"| {chosen[:, 3].mean():.0f} | {chosen[:, 4].mean():.0f} "
                  f"| {chosen[:, 5].mean():.1f} | {int(chosen[:, 6].max())} |")


if __name__ == "__main__":
    main()
