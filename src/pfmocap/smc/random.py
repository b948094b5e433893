"""Fast Gaussian draws from a ``numpy.random.Generator``.

numba compiles numpy's own ziggurat sampler against the Generator's bit
generator, so :func:`standard_normal` returns exactly the numbers (and leaves
the Generator in exactly the state) that ``rng.standard_normal(shape)`` would,
about three times faster on large particle sets. Kernels that need noise
inside a loop take the Generator itself and draw inline.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def fill_standard_normal(rng: np.random.Generator, out: np.ndarray) -> None:
    """Fill the 1-D array ``out`` with standard normal draws from ``rng``, in order."""
    for i in range(out.size):
        out[i] = rng.standard_normal()


def standard_normal(rng: np.random.Generator, shape: int | tuple[int, ...]) -> np.ndarray:
    """Standard normal draws of ``shape`` (float64): the same as ``rng.standard_normal(shape)``."""
    out = np.empty(shape)
    fill_standard_normal(rng, out.reshape(-1))
    return out
