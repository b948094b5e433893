"""Resampling schemes: multinomial, residual, stratified and systematic, all O(N).

Each returns ancestor indices whose offspring counts have
expectation N·wᵢ (Douc, Cappé & Moulines 2005, "Comparison of resampling
schemes for particle filtering"). Weights may be unnormalised. The random
numbers come from a ``numpy.random.Generator``; the merge of sorted uniforms
with the cumulative weights is a single numba pass.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np

from pfmocap.errors import InputError
from pfmocap.smc.weights import check_weights

SCHEMES = ("multinomial", "residual", "stratified", "systematic")


@numba.njit(cache=True)
def _last_positive(w: np.ndarray) -> int:
    for j in range(w.size - 1, -1, -1):
        if w[j] > 0.0:
            return j
    return 0


@numba.njit(cache=True)
def _strata_kernel(w: np.ndarray, offsets: np.ndarray, n: int) -> np.ndarray:
    """Ancestors for the points (i + Uᵢ) / n, i = 0..n-1, against the cumulative weights.

    One uniform per stratum (stratified, ``offsets`` of length n) or one shared
    by all (systematic, length 1).
    """
    total = 0.0
    for j in range(w.size):
        total += w[j]
    last = _last_positive(w)
    shared = offsets.size == 1
    out = np.empty(n, dtype=np.int64)
    step = total / n
    j = 0
    cumulative = w[0]
    for i in range(n):
        u = (i + (offsets[0] if shared else offsets[i])) * step
        while cumulative <= u and j < last:
            j += 1
            cumulative += w[j]
        out[i] = j
    return out


@numba.njit(cache=True)
def _sorted_uniforms_kernel(w: np.ndarray, exponentials: np.ndarray, out: np.ndarray,
                            start: int) -> None:
    """Write n = len(exponentials) - 1 multinomial draws from w into out[start:].

    Sorted uniforms come from normalised partial sums of exponential spacings
    (Devroye 1986, ch. V.3), so the merge is a single O(N + n) pass.
    """
    n = exponentials.size - 1
    if n <= 0:
        return
    total_w = 0.0
    for j in range(w.size):
        total_w += w[j]
    total_e = 0.0
    for k in range(n + 1):
        total_e += exponentials[k]
    last = _last_positive(w)
    scale = total_w / total_e
    j = 0
    cumulative = w[0]
    partial = 0.0
    for i in range(n):
        partial += exponentials[i]
        u = partial * scale
        while cumulative <= u and j < last:
            j += 1
            cumulative += w[j]
        out[start + i] = j


@numba.njit(cache=True)
def _repeat_counts(counts: np.ndarray, out: np.ndarray) -> int:
    """Write index j counts[j] times into out; return how many were written."""
    k = 0
    for j in range(counts.size):
        for _ in range(counts[j]):
            out[k] = j
            k += 1
    return k


def multinomial(w: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """n independent draws from the categorical distribution w, in ascending order."""
    out = np.empty(n, dtype=np.int64)
    _sorted_uniforms_kernel(w, rng.standard_exponential(n + 1), out, 0)
    return out


def residual(w: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """⌊n·wᵢ⌋ copies of each particle, then multinomial on the residual weights."""
    expected = (w / w.sum()) * n
    counts = np.floor(expected).astype(np.int64)
    out = np.empty(n, dtype=np.int64)
    written = _repeat_counts(counts, out)
    remaining = n - written
    if remaining > 0:
        residual_weights = expected - counts
        np.maximum(residual_weights, 0.0, out=residual_weights)
        _sorted_uniforms_kernel(residual_weights, rng.standard_exponential(remaining + 1),
                                out, written)
    return out


def stratified(w: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """One uniform draw in each of n equal strata of [0, 1)."""
    return _strata_kernel(w, rng.random(n), n)


def systematic(w: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """One uniform draw shifted across n equal strata of [0, 1)."""
    return _strata_kernel(w, rng.random(1), n)


_KERNELS: dict[str, Callable[[np.ndarray, np.random.Generator, int], np.ndarray]] = {
    "multinomial": multinomial,
    "residual": residual,
    "stratified": stratified,
    "systematic": systematic,
}


def get_scheme(scheme: str) -> Callable[[np.ndarray, np.random.Generator, int], np.ndarray]:
    """The resampling function called ``scheme`` (one of :data:`SCHEMES`)."""
    try:
        return _KERNELS[scheme]
    except KeyError:
        raise InputError(
            f"unknown resampling scheme {scheme!r}; choose one of {', '.join(SCHEMES)}"
        ) from None


def resample(weights: np.ndarray, scheme: str = "systematic",
             rng: np.random.Generator | int | None = None, n: int | None = None) -> np.ndarray:
    """Ancestor indices (n,) drawn by ``scheme`` so that E[count of i] = n·wᵢ / Σw.

    ``weights`` are non-negative and need not be normalised; ``rng`` is a
    Generator or a seed; ``n`` defaults to the number of weights.
    """
    kernel = get_scheme(scheme)
    w = check_weights(weights)
    n = w.size if n is None else int(n)
    if n < 1:
        raise InputError(f"the number of draws must be at least 1, got {n}")
    return kernel(w, np.random.default_rng(rng), n)


def offspring_counts(ancestors: np.ndarray, n_particles: int) -> np.ndarray:
    """How many times each of n_particles was chosen as an ancestor."""
    return np.bincount(ancestors, minlength=n_particles)
