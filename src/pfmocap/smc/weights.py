"""Importance weights kept in log space: normalisation and effective sample size."""

from __future__ import annotations

from dataclasses import dataclass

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


def check_weights(weights: np.ndarray) -> np.ndarray:
    """Return ``weights`` as float64 if they are finite, non-negative and not all zero."""
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise InputError(f"weights must be a non-empty 1-D array, got shape {w.shape}")
    if not np.isfinite(w).all():
        raise InputError(f"{int((~np.isfinite(w)).sum())} weights are NaN or infinite")
    if w.min() < 0:
        raise InputError(f"weights must be non-negative, the smallest is {w.min():g}")
    if not w.any():
        raise DegenerateWeightsError(f"all {w.size} weights are zero")
    return w


def weighted_mean_cov(x: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean (d,) and covariance (d, d) of particles x (N, d) with Σ W = 1.

    Uses the second moments, Σ Wᵢ xᵢxᵢᵀ - m mᵀ (one pass, no centred copy), and
    falls back to the centred sum where that would cancel more than four digits.
    """
    mean = W @ x
    root_w = np.sqrt(W)[:, None]
    scaled = x * root_w
    second = scaled.T @ scaled
    cov = second - np.outer(mean, mean)
    if np.any(np.diag(cov) < 1e-4 * np.diag(second)):
        scaled = (x - mean) * root_w
        cov = scaled.T @ scaled
    return mean, cov
