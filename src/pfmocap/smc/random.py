"""Gaussian noise for large particle sets, drawn on every core yet reproducible from one seed.

A Generator fills an array on one core only. For big draws, :func:`standard_normal`
splits the output into fixed chunks, seeds one child generator per chunk from
the parent ``rng`` and fills the chunks on a thread pool (numpy releases the
GIL while it draws). The chunking depends on the size alone, never on the
number of threads, so a seed gives the same numbers on every machine.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from functools import cache

import numpy as np

CHUNK = 1 << 16
"""Numbers drawn per child generator; below 2·CHUNK the parent draws directly."""


@cache
def _pool() -> ThreadPoolExecutor | None:
    workers = min(8, os.cpu_count() or 1)
    return ThreadPoolExecutor(workers, thread_name_prefix="pfmocap-rng") if workers > 1 else None


def _fill(seed: int, out: np.ndarray) -> None:
    np.random.Generator(np.random.SFC64(seed)).standard_normal(out=out)


def standard_normal(rng: np.random.Generator, shape: int | tuple[int, ...]) -> np.ndarray:
    """Standard normal draws of ``shape`` (float64), from ``rng``, in parallel when large."""
    out = np.empty(shape)
    flat = out.reshape(-1)
    pool = _pool()
    if pool is None or flat.size < 2 * CHUNK:
        rng.standard_normal(out=flat)
        return out
    starts = range(0, flat.size, CHUNK)
    seeds = rng.integers(0, 2**63, size=len(starts))
    futures = [pool.submit(_fill, int(seed), flat[start:start + CHUNK])
               for seed, start in zip(seeds, starts, strict=True)]
    for future in futures:
        future.result()
    return out
