"""pfmocap batch on Dask against one take after another, and the Dask path's overhead.

Renders ``--takes`` small synthetic takes (CMU 131_01, each its own stretch, ``--frames``
session frames at 30 Hz, realistic noise), then runs the batch on them from empty outputs
— one after another in this process (``--workers 0``, one numba thread) and on a
LocalCluster of two single-threaded workers — interleaved, ``--repeats`` times each
(after a warm-up of both), and prints the medians: the wall time, its ratio to the ideal
(serial ÷ 2), and the per-take overhead of the Dask path (a rerun over finished takes,
which only checks their outputs, on the cluster against in this process, cluster start
included, divided by the takes).

    make bench-batch            # or: python benchmarks/bench_batch.py --takes 6 --repeats 3
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from pathlib import Path

from pfmocap.batch import run_batch
from pfmocap.synth.generate import synthesise
from timing import median_times

CLIP = Path(__file__).resolve().parents[1] / "src" / "pfmocap" / "data" / "131_01.bvh"
CONFIG = """\
exports = ["bvh"]
[init]
n_particles = 150
n_layers = 4
starts = 1
polish = 0
[track]
n_particles = 300
n_layers = 3
refine_evaluations = 300
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--takes", type=int, default=6)
    parser.add_argument("--frames", type=int, default=10, help="session frames a take")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    root = work / "study"
    for k in range(args.takes):
        start = 100 + 40 * k
        synthesise(CLIP, root / f"P{k // 2 + 1}" / f"T{k % 2 + 1}",
                   frames=slice(start, start + 4 * args.frames), fps=30, seed=k,
                   shape_seed=k, progress=False)
    (root / "batch.toml").write_text(CONFIG)

    def batch(workers: int, fresh: bool = True):
        out = work / f"out-{workers}"
        if fresh and out.exists():
            shutil.rmtree(out)
        return lambda: run_batch(root, out, workers=workers, progress=False)

    serial, on_dask = median_times([batch(0), batch(2)], args.repeats)
    rerun_serial, rerun_dask = median_times([batch(0, False), batch(2, False)], args.repeats)
    cores = os.cpu_count()
    print(f"| what | takes × frames | wall (s), median of {args.repeats} | per take (s) "
          "| against the ideal |")
    print("|---|---:|---:|---:|---:|")
    print(f"| one after another (--workers 0, 1 thread) | {args.takes} × {args.frames} "
          f"| {serial:.1f} | {serial / args.takes:.2f} | |")
    print(f"| LocalCluster, 2 workers × 1 thread ({cores} cores) | {args.takes} × "
          f"{args.frames} | {on_dask:.1f} | {on_dask / args.takes:.2f} "
          f"| {on_dask / (serial / 2):.2f} × serial ÷ 2 |")
    print(f"| rerun over finished takes, in this process | {args.takes} | {rerun_serial:.2f} "
          f"| {rerun_serial / args.takes:.3f} | |")
    print(f"| rerun over finished takes, LocalCluster (its start included) | {args.takes} "
          f"| {rerun_dask:.2f} | {rerun_dask / args.takes:.3f} | Dask's overhead "
          f"{(rerun_dask - rerun_serial) / args.takes:.2f} s a take |")
    shutil.rmtree(work)


if __name__ == "__main__":
    main()
