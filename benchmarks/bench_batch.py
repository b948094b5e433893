"""pfmocap batch on Dask against one take after another, and the Dask path's overhead.

Renders ``--takes`` small synthetic takes (CMU 131_01, each its own stretch, ``--frames``
session frames at 30 Hz, realistic noise), then runs ``pfmocap batch`` on them from empty
outputs as a user would, each run a fresh process (imports and numba's cached kernels
loaded in it): one take after another (``--workers 0``, one numba thread) and on a
LocalCluster of two single-threaded workers, interleaved, ``--repeats`` times each, and
prints the medians: the wall time and CPU time (the processes' user + system), the
cluster's wall time against the ideal — the serial run's CPU time over the 2 cores (the
serial run is not one core's: its OpenCV and BLAS threads use ~120 %) — and against the
serial wall time ÷ 2, and the Dask path's overhead a take (a rerun over the finished
takes, which only checks their outputs, on the cluster against in one process, cluster
start included, divided by the takes).

    make bench-batch            # or: python benchmarks/bench_batch.py --takes 6 --repeats 3
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from pfmocap.synth.generate import synthesise
from timing import wall_time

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


def children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far (a batch's
    Dask workers included: their nannies wait for them)."""
    import resource

    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    return used.ru_utime + used.ru_stime


def main() -> None:
    import statistics

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--takes", type=int, default=6)
    parser.add_argument("--frames", type=int, default=20, help="session frames a take")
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

        def run() -> None:
            if fresh and out.exists():
                shutil.rmtree(out)
            done = subprocess.run([sys.executable, "-m", "pfmocap.cli", "batch", str(root),
                                   "--out", str(out), "--workers", str(workers), "--quiet"],
                                  capture_output=True, text=True)
            if done.returncode:
                raise SystemExit(f"pfmocap batch --workers {workers} failed:\n"
                                 f"{done.stdout[-2000:]}{done.stderr[-2000:]}")

        return run

    contenders = {"serial": batch(0), "dask": batch(2), "serial rerun": batch(0, False),
                  "dask rerun": batch(2, False)}
    times: dict[str, list[float]] = {name: [] for name in contenders}
    cpu: dict[str, list[float]] = {name: [] for name in contenders}
    for _ in range(args.repeats):
        for name, run in contenders.items():
            before = children_cpu()
            times[name].append(wall_time(run))
            cpu[name].append(children_cpu() - before)
    serial, on_dask, rerun_serial, rerun_dask = (statistics.median(times[n]) for n in times)
    serial_cpu, dask_cpu = (statistics.median(cpu[n]) for n in ("serial", "dask"))
    cores, n, f = os.cpu_count(), args.takes, args.frames
    print(f"| what | takes × frames | wall (s), median of {args.repeats} | CPU (s) "
          "| per take (s) | against the ideal |")
    print("|---|---:|---:|---:|---:|---:|")
    print(f"| one after another (--workers 0, 1 numba thread) | {n} × {f} | {serial:.1f} "
          f"| {serial_cpu:.1f} ({100 * serial_cpu / serial:.0f} %) | {serial / n:.2f} | |")
    print(f"| LocalCluster, 2 workers × 1 thread ({cores} cores) | {n} × {f} | {on_dask:.1f} "
          f"| {dask_cpu:.1f} ({100 * dask_cpu / on_dask:.0f} %) | {on_dask / n:.2f} "
          f"| {on_dask / (serial_cpu / 2):.2f} × the serial CPU ÷ 2 cores; "
          f"{on_dask / (serial / 2):.2f} × the serial wall ÷ 2 |")
    print(f"| rerun over finished takes, one process | {n} | {rerun_serial:.2f} | "
          f"| {rerun_serial / n:.3f} | |")
    print(f"| rerun over finished takes, LocalCluster (its start included) | {n} "
          f"| {rerun_dask:.2f} | | {rerun_dask / n:.3f} | Dask's overhead "
          f"{(rerun_dask - rerun_serial) / n:.2f} s a take |")
    shutil.rmtree(work)


if __name__ == "__main__":
    main()
