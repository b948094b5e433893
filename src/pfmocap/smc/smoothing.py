"""Backward smoothing of a particle-filter run: p(xₜ | y₀:T) from the filter's samples.

Two classic smoothers reuse the stored weighted samples {xₜⁱ, Wₜⁱ} and the
transition density (Doucet & Johansen 2009, "A tutorial on particle filtering
and smoothing", §5):

* ``marginal`` — the forward-filtering backward smoother (FFBSm), O(N²) per step:
  w_{t|T}ⁱ = Wₜⁱ Σⱼ w_{t+1|T}ʲ p(x_{t+1}ʲ | xₜⁱ) / Σₖ Wₜᵏ p(x_{t+1}ʲ | xₜᵏ).
* ``simulation`` — forward-filtering backward-simulation (FFBSi, Godsill, Doucet
  & West 2004), O(M·N) per step: M whole trajectories drawn from p(x₀:T | y₀:T).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from pfmocap.errors import InputError, ModelError
from pfmocap.smc.filter import FilterResult
from pfmocap.smc.model import StateSpaceModel, checked_log_density, overrides
from pfmocap.smc.weights import weighted_mean_cov

SMOOTHERS = ("marginal", "simulation")
_PAIRS_PER_CHUNK = 1 << 20


@dataclass
class SmoothingResult:
    """Smoothed means (T, d) and covariances; ``log_weights`` (T, N) for the marginal
    smoother, ``trajectories`` (M, T, d) for backward simulation."""

    mean: np.ndarray
    cov: np.ndarray
    method: str
    log_weights: np.ndarray | None = None
    trajectories: np.ndarray | None = None


def _pair_log_transition(model: StateSpaceModel, t: int, x_next: np.ndarray,
                         x: np.ndarray) -> np.ndarray:
    """Matrix L[j, i] = log p(xₜ = x_next[j] | xₜ₋₁ = x[i]), shape (len(x_next), len(x))."""
    m, n = x_next.shape[0], x.shape[0]
    values = model.log_transition(t, np.repeat(x_next, n, axis=0), np.tile(x, (m, 1)))
    return checked_log_density(values, m * n, "log_transition()", t).reshape(m, n)


def _marginal(model: StateSpaceModel, result: FilterResult) -> SmoothingResult:
    history = result.history
    assert history is not None
    T = len(history)
    log_ws = [history[-1].log_weights]
    for t in range(T - 2, -1, -1):
        x, log_W = history[t].particles, history[t].log_weights
        x_next, log_w_next = history[t + 1].particles, log_ws[-1]
        n = x.shape[0]
        rows = max(1, _PAIRS_PER_CHUNK // n)
        accumulated = np.full(n, -np.inf)
        for start in range(0, x_next.shape[0], rows):
            stop = min(start + rows, x_next.shape[0])
            L = _pair_log_transition(model, t + 1, x_next[start:stop], x)
            log_denominator = logsumexp(L + log_W[None, :], axis=1)
            with np.errstate(invalid="ignore"):  # -inf - -inf: a dead, unreachable particle
                row_weights = log_w_next[start:stop] - log_denominator
            row_weights[np.isneginf(log_w_next[start:stop])] = -np.inf
            terms = L + row_weights[:, None]
            accumulated = np.logaddexp(accumulated, logsumexp(terms, axis=0))
        log_smoothed = log_W + accumulated
        log_smoothed -= logsumexp(log_smoothed)
        log_ws.append(log_smoothed)
    log_ws.reverse()
    means, covs = zip(*(weighted_mean_cov(step.particles, np.exp(lw))
                        for step, lw in zip(history, log_ws, strict=True)), strict=True)
    return SmoothingResult(mean=np.array(means), cov=np.array(covs), method="marginal",
                           log_weights=np.array(log_ws))


def _gumbel_argmax(log_w: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One categorical draw per row of unnormalised log-weights (M, N) by the Gumbel-max trick."""
    return np.argmax(log_w + rng.gumbel(size=log_w.shape), axis=1)


def _simulation(model: StateSpaceModel, result: FilterResult, n_trajectories: int,
                rng: np.random.Generator) -> SmoothingResult:
    history = result.history
    assert history is not None
    T, d = len(history), history[0].particles.shape[1]
    m = n_trajectories
    paths = np.empty((m, T, d))
    index = _gumbel_argmax(np.broadcast_to(history[-1].log_weights, (m, history[-1].n_particles)),
                           rng)
    paths[:, -1] = history[-1].particles[index]
    for t in range(T - 2, -1, -1):
        x, log_W = history[t].particles, history[t].log_weights
        rows = max(1, _PAIRS_PER_CHUNK // x.shape[0])
        index = np.empty(m, dtype=np.int64)
        for start in range(0, m, rows):
            stop = min(start + rows, m)
            L = _pair_log_transition(model, t + 1, paths[start:stop, t + 1], x)
            index[start:stop] = _gumbel_argmax(L + log_W[None, :], rng)
        paths[:, t] = x[index]
    mean = paths.mean(axis=0)
    centred = paths - mean
    cov = np.einsum("mti,mtj->tij", centred, centred) / m
    return SmoothingResult(mean=mean, cov=cov, method="simulation", trajectories=paths)


def backward_smoothing(result: FilterResult, method: str = "marginal",
                       n_trajectories: int = 100,
                       seed: int | np.random.Generator | None = 0) -> SmoothingResult:
    """Smooth a filter run kept with ``keep_history=True``, using ``model.log_transition``.

    ``method`` is "marginal" (FFBSm, O(T N²)) or "simulation" (FFBSi, O(T M N)
    for M = ``n_trajectories``).
    """
    if result.history is None:
        raise InputError("smoothing needs the particles of every step: run the filter with "
                         "keep_history=True")
    if np.isnan(result.log_evidence):
        raise InputError("this run's weights are not filtering weights (an annealed particle "
                         "filter); smooth a ParticleFilter run instead")
    model = result.model
    if not overrides(model, "log_transition"):
        raise ModelError(f"smoothing needs {type(model).__name__}.log_transition(t, x, x_prev)")
    if method == "marginal":
        return _marginal(model, result)
    if method == "simulation":
        if int(n_trajectories) != n_trajectories or n_trajectories < 1:
            raise InputError(f"n_trajectories must be a positive integer, got {n_trajectories!r}")
        return _simulation(model, result, int(n_trajectories), np.random.default_rng(seed))
    raise InputError(f"unknown smoother {method!r}; choose one of {', '.join(SMOOTHERS)}")
