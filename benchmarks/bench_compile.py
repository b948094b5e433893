"""Cold start: numba's compile time per kernel, and a short demo run cold against warm.

Each round runs ``pfmocap demo`` on 0.05 s of its clip (3 frames: render, init with one
start and no polish, tracking with a refinement of 96 evaluations, exports, render,
report) in a fresh process whose numba cache (``NUMBA_CACHE_DIR``) is empty, then once more
in a fresh process with the cache the first filled. It prints each compiled function's
compile seconds (its own, less the functions it compiled on the way; medians over the
rounds), then both runs' wall times. What a fresh clone's first ``make demo`` pays over
its second is the difference.

    make bench-compile            # or: python benchmarks/bench_compile.py --rounds 3
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np


def child(result_file: Path, out: Path) -> None:
    """Run the short demo with numba's compilations timed; write the times as JSON."""
    import numba.core.dispatcher as dispatcher

    own = defaultdict(float)
    stack: list[list[float]] = []  # [start, time spent compiling others inside]
    compile_one = dispatcher.Dispatcher.compile

    def timed(self, signature):
        stack.append([time.perf_counter(), 0.0])
        try:
            return compile_one(self, signature)
        finally:
            start, inner = stack.pop()
            spent = time.perf_counter() - start
            function = self.py_func
            own[f"{function.__module__}.{function.__qualname__}"] += spent - inner
            if stack:
                stack[-1][1] += spent

    dispatcher.Dispatcher.compile = timed
    from pfmocap.demo import run_demo

    started = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        run_demo(out, seconds=0.05, starts=1, polish=0, refine=96, overwrite=True)
    result_file.write_text(json.dumps({"wall_s": time.perf_counter() - started,
                                       "compile_s": dict(own)}))


def run_child(cache: Path, out: Path) -> dict:
    with tempfile.TemporaryDirectory() as scratch:
        result_file = Path(scratch) / "times.json"
        environment = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
        subprocess.run([sys.executable, __file__, "--child", str(result_file), str(out)],
                       env=environment, check=True)
        return json.loads(result_file.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--child", nargs=2, type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(*args.child)
        return
    cold, warm = [], []
    for _ in range(args.rounds):
        with tempfile.TemporaryDirectory() as work:
            cache, out = Path(work) / "numba-cache", Path(work) / "demo"
            cold.append(run_child(cache, out))
            warm.append(run_child(cache, out))
    functions = sorted({name for run in cold for name in run["compile_s"]},
                       key=lambda name: -np.median([r["compile_s"].get(name, 0.0)
                                                    for r in cold]))
    print(f"`pfmocap demo` on 3 frames, {args.rounds} rounds (medians; min–max)\n")
    print("| compiled function (own time) | cold run (s) | warm run (s) |")
    print("|---|---:|---:|")
    for name in functions:
        seconds = [r["compile_s"].get(name, 0.0) for r in cold]
        again = [r["compile_s"].get(name, 0.0) for r in warm]
        if max(seconds) >= 0.05:
            print(f"| {name} | {np.median(seconds):.2f} | {np.median(again):.2f} |")
    for label, runs in (("all compilation", None), ("wall time of the run", "wall_s")):
        values = [[sum(r["compile_s"].values()) if runs is None else r[runs] for r in rs]
                  for rs in (cold, warm)]
        print(f"| **{label}** | " + " | ".join(
            f"{np.median(v):.1f} ({min(v):.1f}–{max(v):.1f})" for v in values) + " |")


if __name__ == "__main__":
    main()
