"""Timing helpers shared by the benchmarks: medians of repeated runs after a warm-up."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def wall_time(fn: Callable[[], object]) -> float:
    """Wall time of one call of ``fn``."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def median_times(fns: list[Callable[[], object]], repeats: int) -> list[float]:
    """Median wall time of each function, run interleaved (A B A B …) after a warm-up,
    so that a noisy machine slows every contender alike."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, record in zip(fns, times, strict=True):
            record.append(wall_time(fn))
    return [statistics.median(record) for record in times]


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn`` over ``repeats`` calls, after one warm-up call."""
    return median_times([fn], repeats)[0]
