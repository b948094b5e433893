"""Exact references: the Kalman filter with the Rauch–Tung–Striebel smoother, and the EKF.

Same time convention as the particle filters: x₀ ~ N(m0, P0) is observed by
y₀; for t ≥ 1, xₜ = F xₜ₋₁ + vₜ, vₜ ~ N(0, Q), and yₜ = H xₜ + wₜ, wₜ ~ N(0, R).
An observation that is None is skipped (prediction only).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from pfmocap.errors import InputError

_LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass
class KalmanResult:
    """Filtered and one-step predicted moments and the exact log-likelihood.

    ``transition_matrices[t]`` is the (linearised) F that moved xₜ₋₁ to xₜ;
    entry 0 is the identity.
    """

    mean: np.ndarray
    cov: np.ndarray
    predicted_mean: np.ndarray
    predicted_cov: np.ndarray
    log_evidence: float
    log_evidence_increments: np.ndarray
    transition_matrices: np.ndarray

    def smooth(self) -> tuple[np.ndarray, np.ndarray]:
        """Rauch–Tung–Striebel smoothed means (T, d) and covariances (T, d, d)."""
        mean_s, cov_s = self.mean.copy(), self.cov.copy()
        for t in range(len(mean_s) - 2, -1, -1):
            F, pred_cov = self.transition_matrices[t + 1], self.predicted_cov[t + 1]
            gain = np.linalg.solve(pred_cov, F @ self.cov[t]).T  # Pₜ Fᵀ P⁻¹ₜ₊₁|ₜ
            mean_s[t] = self.mean[t] + gain @ (mean_s[t + 1] - self.predicted_mean[t + 1])
            cov_s[t] = self.cov[t] + gain @ (cov_s[t + 1] - pred_cov) @ gain.T
        return mean_s, cov_s


def _matrix(name: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    arr = np.atleast_2d(np.asarray(value, dtype=np.float64))
    if arr.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr


def _gaussian_update(mean: np.ndarray, cov: np.ndarray, y: np.ndarray, y_pred: np.ndarray,
                     H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Condition N(mean, cov) on y = H x + w; return the posterior and log N(y; y_pred, S)."""
    S = H @ cov @ H.T + R
    factor = cho_factor(S, lower=True)
    innovation = y - y_pred
    gain = cho_solve(factor, H @ cov).T
    new_mean = mean + gain @ innovation
    new_cov = cov - gain @ S @ gain.T
    new_cov = 0.5 * (new_cov + new_cov.T)
    log_det = 2.0 * float(np.sum(np.log(np.diag(factor[0]))))
    log_lik = -0.5 * (innovation @ cho_solve(factor, innovation) + log_det + y.size * _LOG_2PI)
    return new_mean, new_cov, float(log_lik)


Prediction = Callable[[int, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _run_gaussian_filter(observations: Iterable[Any], m0: np.ndarray, P0: np.ndarray,
                         Q: np.ndarray, R: np.ndarray, predict: Prediction,
                         observe: Prediction) -> KalmanResult:
    """Kalman recursion for ``predict(t, x) -> (f(x), F)``, ``observe(t, x) -> (h(x), H)``."""
    d = m0.size
    means, covs, pmeans, pcovs, incs, jacobians = [], [], [], [], [], []
    mean, cov = m0, P0
    for t, y in enumerate(observations):
        F = np.eye(d)
        if t > 0:
            mean, F = predict(t, mean)
            cov = F @ cov @ F.T + Q
        pmeans.append(mean)
        pcovs.append(cov)
        jacobians.append(F)
        if y is None:
            incs.append(0.0)
        else:
            y = np.atleast_1d(np.asarray(y, dtype=np.float64))
            y_pred, H = observe(t, mean)
            mean, cov, log_lik = _gaussian_update(mean, cov, y, y_pred, H, R)
            incs.append(log_lik)
        means.append(mean)
        covs.append(cov)
    if not means:
        raise InputError("the observation sequence is empty; a filter needs at least one")
    return KalmanResult(mean=np.array(means), cov=np.array(covs),
                        predicted_mean=np.array(pmeans), predicted_cov=np.array(pcovs),
                        log_evidence=float(np.sum(incs)), log_evidence_increments=np.array(incs),
                        transition_matrices=np.array(jacobians))


class KalmanFilter:
    """The exact filter of a linear-Gaussian state-space model."""

    def __init__(self, F: Any, Q: Any, H: Any, R: Any, m0: Any, P0: Any) -> None:
        self.m0 = np.atleast_1d(np.asarray(m0, dtype=np.float64))
        d = self.m0.size
        self.F = _matrix("F", F, (d, d))
        self.Q = _matrix("Q", Q, (d, d))
        self.P0 = _matrix("P0", P0, (d, d))
        self.H = np.atleast_2d(np.asarray(H, dtype=np.float64))
        if self.H.shape[1] != d:
            raise InputError(f"H must have {d} columns, got shape {self.H.shape}")
        self.R = _matrix("R", R, (self.H.shape[0],) * 2)

    def run(self, observations: Iterable[Any]) -> KalmanResult:
        """Filter a sequence of observations (each (k,), or None for a gap)."""
        return _run_gaussian_filter(observations, self.m0, self.P0, self.Q, self.R,
                                    lambda t, x: (self.F @ x, self.F),
                                    lambda t, x: (self.H @ x, self.H))


class ExtendedKalmanFilter:
    """The extended Kalman filter: the Kalman update on first-order linearisations.

    ``f(t, x)`` and ``h(t, x)`` are the mean transition and observation
    functions of a single state (d,), ``f_jacobian`` and ``h_jacobian`` their
    Jacobians; Q and R the additive noise covariances. ``smooth()`` of its
    result is the extended RTS smoother.
    """

    def __init__(self, f: Callable[[int, np.ndarray], np.ndarray],
                 f_jacobian: Callable[[int, np.ndarray], np.ndarray],
                 h: Callable[[int, np.ndarray], np.ndarray],
                 h_jacobian: Callable[[int, np.ndarray], np.ndarray],
                 Q: Any, R: Any, m0: Any, P0: Any) -> None:
        self.f, self.f_jacobian, self.h, self.h_jacobian = f, f_jacobian, h, h_jacobian
        self.m0 = np.atleast_1d(np.asarray(m0, dtype=np.float64))
        d = self.m0.size
        self.Q = _matrix("Q", Q, (d, d))
        self.P0 = _matrix("P0", P0, (d, d))
        self.R = np.atleast_2d(np.asarray(R, dtype=np.float64))

    def _predict(self, t: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (np.atleast_1d(self.f(t, x)).astype(np.float64),
                np.atleast_2d(self.f_jacobian(t, x)))

    def _observe(self, t: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.atleast_1d(self.h(t, x)), np.atleast_2d(self.h_jacobian(t, x))

    def run(self, observations: Iterable[Any]) -> KalmanResult:
        """Filter a sequence; ``log_evidence`` is that of the linearised model."""
        return _run_gaussian_filter(observations, self.m0, self.P0, self.Q, self.R,
                                    self._predict, self._observe)
