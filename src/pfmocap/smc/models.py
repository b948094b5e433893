"""Reference state-space models with known answers, for tests, benchmarks and examples."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from pfmocap.smc.kalman import ExtendedKalmanFilter, KalmanFilter
from pfmocap.smc.model import StateSpaceModel
from pfmocap.smc.random import standard_normal

_LOG_2PI = float(np.log(2.0 * np.pi))


def _row_norms_squared(z: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", z, z)


@numba.njit(cache=True)
def _whitened_residual_norms(x: np.ndarray, A: np.ndarray, c: np.ndarray) -> np.ndarray:
    """|A x[i] - c|² for every row (the Mahalanobis term of a Gaussian likelihood)."""
    n, d = x.shape
    k = A.shape[0]
    out = np.empty(n)
    for i in range(n):
        total = 0.0
        for a in range(k):
            r = -c[a]
            for b in range(d):
                r += A[a, b] * x[i, b]
            total += r * r
        out[i] = total
    return out


class Gaussian:
    """A zero-mean Gaussian N(0, Σ) with a batched sampler and log-density."""

    def __init__(self, cov: Any) -> None:
        self.cov = np.atleast_2d(np.asarray(cov, dtype=np.float64))
        self.dim = self.cov.shape[0]
        self.chol = np.linalg.cholesky(self.cov)
        self.whitener = np.linalg.inv(self.chol)  # L⁻¹, so that L⁻¹ e ~ N(0, I)
        self.log_norm = -np.sum(np.log(np.diag(self.chol))) - 0.5 * self.dim * _LOG_2PI

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n draws (n, dim)."""
        return standard_normal(rng, (n, self.dim)) @ self.chol.T

    def log_pdf(self, e: np.ndarray) -> np.ndarray:
        """log N(e; 0, Σ) for rows of e (n, dim)."""
        return self.log_norm - 0.5 * _row_norms_squared(e @ self.whitener.T)


class LinearGaussianModel(StateSpaceModel):
    """xₜ = F xₜ₋₁ + N(0, Q), yₜ = H xₜ + N(0, R), x₀ ~ N(m0, P0).

    Its exact filter is :meth:`kalman_filter`. It also carries the locally
    optimal proposal p(xₜ | xₜ₋₁, yₜ), under which the incremental weight is
    p(yₜ | xₜ₋₁) whatever xₜ is drawn (Doucet, Godsill & Andrieu 2000).
    """

    def __init__(self, F: Any, Q: Any, H: Any, R: Any, m0: Any, P0: Any) -> None:
        self.F = np.atleast_2d(np.asarray(F, dtype=np.float64))
        self.H = np.atleast_2d(np.asarray(H, dtype=np.float64))
        self.m0 = np.atleast_1d(np.asarray(m0, dtype=np.float64))
        self.process, self.noise, self.prior = Gaussian(Q), Gaussian(R), Gaussian(P0)
        Q_inv = np.linalg.inv(self.process.cov)
        R_inv_H = np.linalg.solve(self.noise.cov, self.H)
        optimal_cov = np.linalg.inv(Q_inv + self.H.T @ R_inv_H)
        self.optimal = Gaussian(0.5 * (optimal_cov + optimal_cov.T))
        self._optimal_state_gain = optimal_cov @ Q_inv @ self.F  # μ = A x' + B y
        self._optimal_obs_gain = optimal_cov @ R_inv_H.T
        self._whitened_H = self.noise.whitener @ self.H  # log p(y|x) = c - |L⁻¹y - L⁻¹H x|² / 2

    @property
    def dim(self) -> int:
        """State dimension d."""
        return self.m0.size

    def kalman_filter(self) -> KalmanFilter:
        """The exact Kalman filter of this model."""
        return KalmanFilter(self.F, self.process.cov, self.H, self.noise.cov, self.m0,
                            self.prior.cov)

    def simulate(self, rng: np.random.Generator, T: int) -> tuple[np.ndarray, np.ndarray]:
        """A state path (T, d) and its observations (T, k)."""
        x = np.empty((T, self.dim))
        x[0] = self.m0 + self.prior.sample(rng, 1)[0]
        for t in range(1, T):
            x[t] = self.F @ x[t - 1] + self.process.sample(rng, 1)[0]
        y = x @ self.H.T + self.noise.sample(rng, T)
        return x, y

    def initial(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return self.m0 + self.prior.sample(rng, n)

    def transition(self, rng: np.random.Generator, t: int, x_prev: np.ndarray) -> np.ndarray:
        x = self.process.sample(rng, x_prev.shape[0])
        x += x_prev @ self.F.T
        return x

    def log_likelihood(self, t: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        whitened_y = self.noise.whitener @ np.atleast_1d(np.asarray(y, dtype=np.float64))
        squared = _whitened_residual_norms(np.ascontiguousarray(x), self._whitened_H, whitened_y)
        return self.noise.log_norm - 0.5 * squared

    def log_transition(self, t: int, x: np.ndarray, x_prev: np.ndarray) -> np.ndarray:
        return self.process.log_pdf(x - x_prev @ self.F.T)

    def _optimal_mean(self, x_prev: np.ndarray, y: np.ndarray) -> np.ndarray:
        y = np.atleast_1d(np.asarray(y, dtype=np.float64))
        return x_prev @ self._optimal_state_gain.T + self._optimal_obs_gain @ y

    def proposal(self, rng: np.random.Generator, t: int, x_prev: np.ndarray,
                 y: np.ndarray) -> np.ndarray:
        return self._optimal_mean(x_prev, y) + self.optimal.sample(rng, x_prev.shape[0])

    def log_proposal(self, t: int, x: np.ndarray, x_prev: np.ndarray,
                     y: np.ndarray) -> np.ndarray:
        return self.optimal.log_pdf(x - self._optimal_mean(x_prev, y))


class GrowthModel(StateSpaceModel):
    """The univariate non-stationary growth model (Gordon, Salmond & Smith 1993, §4.1).

    xₜ = xₜ₋₁/2 + 25 xₜ₋₁/(1 + xₜ₋₁²) + 8 cos(1.2 t) + N(0, q),
    yₜ = xₜ²/20 + N(0, r), with q = 10, r = 1 and x₀ ~ N(0, p0), p0 = 5.
    The posterior is bimodal (the sign of x is unobserved), which defeats the EKF.
    """

    def __init__(self, q: float = 10.0, r: float = 1.0, p0: float = 5.0) -> None:
        self.q, self.r, self.p0 = float(q), float(r), float(p0)

    @staticmethod
    def drift(t: int, x: np.ndarray) -> np.ndarray:
        """Mean of xₜ given xₜ₋₁ = x."""
        return 0.5 * x + 25.0 * x / (1.0 + x * x) + 8.0 * np.cos(1.2 * t)

    @staticmethod
    def drift_jacobian(t: int, x: np.ndarray) -> np.ndarray:
        """d drift / dx."""
        return np.atleast_2d(0.5 + 25.0 * (1.0 - x * x) / (1.0 + x * x) ** 2)

    @staticmethod
    def measurement(t: int, x: np.ndarray) -> np.ndarray:
        """Mean of yₜ given xₜ = x."""
        return x * x / 20.0

    @staticmethod
    def measurement_jacobian(t: int, x: np.ndarray) -> np.ndarray:
        """d measurement / dx."""
        return np.atleast_2d(x / 10.0)

    def simulate(self, rng: np.random.Generator, T: int) -> tuple[np.ndarray, np.ndarray]:
        """A state path (T, 1) and its observations (T, 1)."""
        x = np.empty(T)
        x[0] = rng.normal(0.0, np.sqrt(self.p0))
        for t in range(1, T):
            x[t] = self.drift(t, x[t - 1]) + rng.normal(0.0, np.sqrt(self.q))
        y = self.measurement(0, x) + rng.normal(0.0, np.sqrt(self.r), T)
        return x[:, None], y[:, None]

    def extended_kalman_filter(self) -> ExtendedKalmanFilter:
        """The EKF of this model, the classic baseline it defeats."""
        return ExtendedKalmanFilter(self.drift, self.drift_jacobian, self.measurement,
                                    self.measurement_jacobian, [[self.q]], [[self.r]],
                                    [0.0], [[self.p0]])

    def initial(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.normal(0.0, np.sqrt(self.p0), (n, 1))

    def transition(self, rng: np.random.Generator, t: int, x_prev: np.ndarray) -> np.ndarray:
        return self.drift(t, x_prev) + rng.normal(0.0, np.sqrt(self.q), x_prev.shape)

    def log_likelihood(self, t: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        e = np.asarray(y, dtype=np.float64).reshape(-1)[0] - self.measurement(t, x[:, 0])
        return -0.5 * (e * e / self.r + np.log(2.0 * np.pi * self.r))

    def log_transition(self, t: int, x: np.ndarray, x_prev: np.ndarray) -> np.ndarray:
        e = x[:, 0] - self.drift(t, x_prev[:, 0])
        return -0.5 * (e * e / self.q + np.log(2.0 * np.pi * self.q))
