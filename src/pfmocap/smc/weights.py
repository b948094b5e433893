"""Importance weights kept in log space: normalisation and effective sample size."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from pfmocap.errors import DegenerateWeightsError, InputError


def log_sum_exp(log_values: np.ndarray) -> float:
    """log Σ exp(aᵢ), stable for any magnitude; -inf when every aᵢ is -inf."""
    peak = float(np.max(log_values))
    if not np.isfinite(peak):
        return peak
    return peak + float(np.log(np.sum(np.exp(log_values - peak))))


@dataclass(frozen=True)
class Weights:
    """Normalised importance weights from log-weights (the `particles` library's idea).

    ``lw`` are the log-weights as given, ``W`` the normalised weights (Σ W = 1),
    ``log_W`` their logarithm, ``log_mean`` = log((1/N) Σ exp(lw)), which is the
    increment of the log-evidence when ``lw`` are incremental weights of an
    equally weighted sample, and ``ess`` the effective sample size 1 / Σ W².
    """

    lw: np.ndarray
    W: np.ndarray
    log_W: np.ndarray
    log_sum: float
    ess: float

    @property
    def log_mean(self) -> float:
        """log of the mean of the unnormalised weights."""
        return self.log_sum - float(np.log(self.lw.size))

    @classmethod
    def from_log(cls, log_weights: np.ndarray, *, where: str = "") -> Weights:
        """Normalise log-weights; raise if all are -inf or any is NaN or +inf."""
        lw = np.asarray(log_weights, dtype=np.float64)
        if lw.ndim != 1 or lw.size == 0:
            raise InputError(f"log-weights must be a non-empty 1-D array, got shape {lw.shape}")
        peak = float(lw.max())  # NaN propagates through max
        if np.isnan(peak):
            bad = int(np.isnan(lw).sum())
            raise DegenerateWeightsError(f"{bad} of {lw.size} log-weights are NaN{where}")
        if peak == np.inf:
            raise DegenerateWeightsError(f"a log-weight is +inf{where}")
        if peak == -np.inf:
            raise DegenerateWeightsError(
                f"every one of the {lw.size} particles has zero weight (log-weight -inf){where}"
            )
        W = lw - peak
        np.exp(W, out=W)
        total = float(W.sum())
        W *= 1.0 / total
        log_sum = peak + float(np.log(total))
        return cls(lw=lw, W=W, log_W=lw - log_sum, log_sum=log_sum, ess=1.0 / float(W @ W))


def effective_sample_size(weights: np.ndarray, *, log: bool = False) -> float:
    """Effective sample size N_eff = 1 / Σ wᵢ² of normalised weights (thesis eq. 3.3.6).

    ``weights`` need not be normalised; with ``log=True`` they are log-weights.
    """
    if log:
        return Weights.from_log(weights).ess
    w = check_weights(weights)
    total = w.sum()
    return float(total * total / (w @ w))


@numba.njit(cache=True)
def _weight_summary(w: np.ndarray) -> tuple[int, float, float]:
    """(number of NaN or infinite weights, smallest weight, sum) in one pass."""
    bad = 0
    smallest = np.inf
    total = 0.0
    for v in w:
        if not np.isfinite(v):
            bad += 1
        else:
            smallest = min(smallest, v)
            total += v
    return bad, smallest, total


def check_weights(weights: np.ndarray) -> np.ndarray:
    """``weights`` divided by their largest, if they are finite, non-negative and not all zero.

    The division keeps sums finite and exact for weights near the ends of the
    float range (1e-300 or 1e300); every use here is invariant to scale.
    """
    w = np.ascontiguousarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise InputError(f"weights must be a non-empty 1-D array, got shape {w.shape}")
    bad, smallest, total = _weight_summary(w)
    if bad:
        raise InputError(f"{bad} of {w.size} weights are NaN or infinite")
    if smallest < 0:
        raise InputError(f"weights must be non-negative, the smallest is {smallest:g}")
    if total == 0.0 or w.max() == 0.0:
        raise DegenerateWeightsError(f"all {w.size} weights are zero")
    return w / w.max()


_SMALL_DIMENSION = 16


@numba.njit(cache=True)
def _shifted_moments(x: np.ndarray, W: np.ndarray,
                     reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Σ Wᵢ (xᵢ - c) and the lower triangle of Σ Wᵢ (xᵢ - c)(xᵢ - c)ᵀ, c = reference."""
    n, d = x.shape
    first = np.zeros(d)
    second = np.zeros((d, d))
    row = np.empty(d)
    for i in range(n):
        for a in range(d):
            row[a] = x[i, a] - reference[a]
        w = W[i]
        for a in range(d):
            wa = w * row[a]
            first[a] += wa
            for b in range(a + 1):
                second[a, b] += wa * row[b]
    return first, second


def weighted_mean_cov(x: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean (d,) and covariance (d, d) of particles x (N, d) with Σ W = 1.

    Moments are taken about c = the heaviest particle (so |m - c| is of the
    order of the spread and little cancels): cov = Σ Wᵢ (xᵢ-c)(xᵢ-c)ᵀ -
    (m-c)(m-c)ᵀ. One numba pass for small d; BLAS for large d.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    reference = x[int(np.argmax(W))].copy()
    if x.shape[1] <= _SMALL_DIMENSION:
        offset, lower = _shifted_moments(x, np.ascontiguousarray(W), reference)
        second = np.tril(lower) + np.tril(lower, -1).T
    else:
        scaled = (x - reference) * np.sqrt(W)[:, None]
        second = scaled.T @ scaled
        offset = W @ x - reference
    return reference + offset, second - np.outer(offset, offset)
