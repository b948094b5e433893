"""Annealed importance sampling of a likelihood and the annealed particle filter.

Deutscher & Reid (2005), "Articulated body motion capture by stochastic
search", IJCV 61(2). Each layer m weights the particles by p(y|x)^βₘ, with βₘ
chosen so that the survival rate α = (Σw)² / (N Σw²) of the tempered weights
equals the target, resamples, and diffuses with Gaussian noise whose variance
is multiplied by ``variance_decay`` (default 0.5, the paper's choice of the
survival rate) from one layer to the next.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq

from pfmocap.errors import DegenerateWeightsError, InputError
from pfmocap.smc.filter import FilterResult, FilterStep, check_filter_settings, collect
from pfmocap.smc.model import StateSpaceModel, checked_log_density, checked_particles
from pfmocap.smc.random import standard_normal
from pfmocap.smc.resampling import get_scheme
from pfmocap.smc.weights import Weights, weighted_mean_cov

BOUNDARY_MODES = ("reflect", "clip")
_BETA_MAX = 1e12


@dataclass
class AnnealingResult:
    """Outcome of :func:`anneal`: the weighted final layer and the best particle seen."""

    particles: np.ndarray
    weights: np.ndarray
    log_likelihoods: np.ndarray
    betas: np.ndarray
    survival_rates: np.ndarray
    best: np.ndarray
    best_log_likelihood: float
    n_evaluations: int

    @property
    def mean(self) -> np.ndarray:
        """Weighted mean of the final layer."""
        return self.weights @ self.particles


def survival_rate(log_likelihoods: np.ndarray, beta: float) -> float:
    """α(β) = (Σw)² / (N Σw²) for w = exp(β · log-likelihood); -inf entries weigh 0."""
    shifted = log_likelihoods - np.max(log_likelihoods)
    w = np.exp(beta * shifted) if beta > 0 else np.isfinite(shifted).astype(np.float64)
    return float(w.sum() ** 2 / (w.size * (w @ w)))


def find_beta(log_likelihoods: np.ndarray, target: float) -> float:
    """The exponent β ≥ 0 whose tempered weights have survival rate ``target``.

    α(β) falls from the fraction of finite log-likelihoods at β → 0⁺ to the
    fraction of particles tied at the maximum as β → ∞; when the target lies
    outside that range the nearer end is returned (a tiny β, or ``_BETA_MAX``).
    """
    if np.any(log_likelihoods == np.inf):
        raise DegenerateWeightsError("a log-likelihood is +inf; annealing needs finite values")
    finite = log_likelihoods[np.isfinite(log_likelihoods)]
    if finite.size == 0:
        raise DegenerateWeightsError(
            f"every one of the {log_likelihoods.size} particles has log-likelihood -inf")
    shifted = finite - finite.max()
    magnitude = float(np.max(np.abs(shifted)))
    spread = magnitude * float(np.std(shifted / magnitude)) if magnitude > 0 else 0.0
    if spread == 0.0:
        return _BETA_MAX if finite.size == log_likelihoods.size else 1.0
    low = 1e-12 / spread
    if survival_rate(log_likelihoods, low) <= target:
        return low
    high = 1.0 / spread
    if not np.isfinite(high) or high <= 0.0:
        return _BETA_MAX
    while survival_rate(log_likelihoods, high) > target:
        high *= 4.0
        if high > _BETA_MAX:
            return _BETA_MAX
    return float(brentq(lambda b: np.log(survival_rate(log_likelihoods, b)) - np.log(target),
                        low, high, xtol=1e-10 * high, rtol=1e-8))


def apply_bounds(x: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 mode: str = "reflect") -> np.ndarray:
    """Bring x back into [lower, upper] per dimension, in place.

    ``reflect`` mirrors at the bounds (folding repeatedly, so any excursion
    lands inside); ``clip`` sets values outside to the nearest bound.
    Infinite bounds are never touched.
    """
    if mode == "clip":
        np.clip(x, lower, upper, out=x)
        return x
    both = np.isfinite(lower) & np.isfinite(upper)
    if both.any():
        lo, width = lower[both], upper[both] - lower[both]
        folded = np.mod(x[:, both] - lo, 2.0 * width)
        x[:, both] = lo + np.where(folded > width, 2.0 * width - folded, folded)
    lower_only = np.isfinite(lower) & ~both
    if lower_only.any():
        x[:, lower_only] = lower[lower_only] + np.abs(x[:, lower_only] - lower[lower_only])
    upper_only = np.isfinite(upper) & ~both
    if upper_only.any():
        x[:, upper_only] = upper[upper_only] - np.abs(upper[upper_only] - x[:, upper_only])
    return x


def _as_bounds(bounds: Any, d: int) -> tuple[np.ndarray, np.ndarray] | None:
    if bounds is None:
        return None
    try:
        lower, upper = bounds
    except (TypeError, ValueError):
        raise InputError("bounds must be a pair (lower, upper) of scalars or (d,) arrays") from None
    lower = np.broadcast_to(np.asarray(lower, dtype=np.float64), (d,)).copy()
    upper = np.broadcast_to(np.asarray(upper, dtype=np.float64), (d,)).copy()
    if np.any(lower >= upper):
        bad = int(np.argmax(lower >= upper))
        raise InputError(f"bounds: lower[{bad}] = {lower[bad]} is not below upper = {upper[bad]}")
    return lower, upper


def _as_noise(noise_std: Any, d: int) -> np.ndarray:
    sigma = np.broadcast_to(np.asarray(noise_std, dtype=np.float64), (d,)).copy()
    if not np.isfinite(sigma).all() or np.any(sigma < 0):
        raise InputError(f"noise_std must be finite and non-negative, got {noise_std!r}")
    return sigma


def check_annealing_settings(n_layers: int, survival: float, variance_decay: float,
                             boundary: str) -> None:
    """Validate the settings of the annealing schedule."""
    if int(n_layers) != n_layers or n_layers < 1:
        raise InputError(f"n_layers must be a positive integer, got {n_layers!r}")
    if not 0.0 < survival < 1.0:
        raise InputError(f"survival_rate must lie in (0, 1), got {survival}")
    if not 0.0 < variance_decay <= 1.0:
        raise InputError(f"variance_decay must lie in (0, 1], got {variance_decay}")
    if boundary not in BOUNDARY_MODES:
        raise InputError(f"boundary must be one of {BOUNDARY_MODES}, got {boundary!r}")


def anneal(log_likelihood: Callable[[np.ndarray], np.ndarray], particles: np.ndarray,
           noise_std: float | np.ndarray | str, n_layers: int = 10, survival_rate: float = 0.5,
           seed: int | None = 0, bounds: Any = None, *, variance_decay: float = 0.5,
           boundary: str = "reflect", resampling: str = "systematic",
           adaptive_scale: float = 0.5,
           rng: np.random.Generator | None = None) -> AnnealingResult:
    """Annealed search of ``log_likelihood`` from an equally weighted sample (N, d).

    Layer m = 0 … n_layers-1 evaluates the likelihood, picks βₘ for the target
    survival rate and weights by exp(βₘ · log p); every layer but the last then
    resamples and adds N(0, diag(noise_std² · variance_decayᵐ)), kept inside
    ``bounds`` = (lower, upper) by ``boundary`` ("reflect" or "clip"). With
    ``noise_std="adaptive"`` the diffusion's standard deviation is instead
    ``adaptive_scale`` × the weighted spread of the particles in each dimension
    (Deutscher & Reid's adaptive diffusion), which needs no units. Costs
    N · n_layers likelihood evaluations. ``rng`` overrides ``seed``.

    The default schedule (α = 0.5 survival, variance halved per layer) refines
    a cloud that already surrounds the mode, as in tracking; for a global
    search from far away, use more layers and a slower ``variance_decay``.
    """
    x = np.array(particles, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 2:
        raise InputError(f"particles must be an array (N, d) with N ≥ 2, got shape {x.shape}")
    n, d = x.shape
    check_annealing_settings(n_layers, survival_rate, variance_decay, boundary)
    adaptive = isinstance(noise_std, str)
    if adaptive and noise_std != "adaptive":
        raise InputError(
            f"noise_std must be a number, an array (d,) or 'adaptive', got {noise_std!r}")
    sigma = None if adaptive else _as_noise(noise_std, d)
    limits = _as_bounds(bounds, d)
    scheme = get_scheme(resampling)
    rng = np.random.default_rng(seed) if rng is None else rng

    betas, rates = [], []
    best, best_ll = x[0].copy(), -np.inf
    weights = None
    for layer in range(n_layers):
        ll = checked_log_density(log_likelihood(x), n, "log_likelihood()",
                                 f"annealing layer {layer}")
        top = int(np.argmax(ll))
        if ll[top] > best_ll:
            best, best_ll = x[top].copy(), float(ll[top])
        beta = find_beta(ll, survival_rate)
        weights = Weights.from_log(beta * (ll - ll[top]), where=f" in annealing layer {layer}")
        betas.append(beta)
        rates.append(weights.ess / n)
        if layer == n_layers - 1:
            break
        if adaptive:
            centred = x - weights.W @ x
            sigma_layer = np.sqrt(weights.W @ (centred * centred)) * adaptive_scale
        else:
            sigma_layer = sigma * variance_decay ** (layer / 2.0)
        x = x[scheme(weights.W, rng, n)]
        x += standard_normal(rng, (n, d)) * sigma_layer
        if limits is not None:
            apply_bounds(x, *limits, mode=boundary)
    assert weights is not None
    return AnnealingResult(particles=x, weights=weights.W, log_likelihoods=ll,
                           betas=np.array(betas), survival_rates=np.array(rates), best=best,
                           best_log_likelihood=best_ll, n_evaluations=n * n_layers)


class AnnealedParticleFilter:
    """Deutscher & Reid's annealed particle filter: transition, then :func:`anneal`.

    At each time step the resampled particles of the previous step move by the
    model's transition (t ≥ 1; the prior at t = 0), are annealed on the
    likelihood of yₜ, and the final layer's weighted sample is the estimate.
    ``noise_std`` is that of :func:`anneal`; the default, "adaptive", scales the
    diffusion with the spread of the particles. Its ``log_evidence`` is NaN:
    annealed weights do not estimate p(y₁:T).
    """

    def __init__(self, model: StateSpaceModel, n_particles: int = 1000, n_layers: int = 10,
                 survival_rate: float = 0.5, noise_std: float | np.ndarray | str = "adaptive",
                 bounds: Any = None, seed: int | np.random.Generator | None = 0, *,
                 variance_decay: float = 0.5, boundary: str = "reflect",
                 resampling: str = "systematic") -> None:
        check_filter_settings(n_particles, resampling)
        if n_particles < 2:
            raise InputError(f"annealing needs at least 2 particles, got {n_particles}")
        check_annealing_settings(n_layers, survival_rate, variance_decay, boundary)
        self.model = model
        self.n_particles = int(n_particles)
        self.n_layers = int(n_layers)
        self.survival_rate = float(survival_rate)
        self.noise_std = noise_std
        self.bounds = bounds
        self.seed = seed
        self.variance_decay = float(variance_decay)
        self.boundary = boundary
        self.resampling = resampling

    def iterate(self, observations: Iterable[Any]) -> Iterator[FilterStep]:
        """Filter step by step; each step's ``extra`` holds ``best`` and ``betas``."""
        model, n = self.model, self.n_particles
        rng = np.random.default_rng(self.seed)
        scheme = get_scheme(self.resampling)
        x_prev: np.ndarray | None = None
        ancestors: np.ndarray | None = None
        limits: tuple[np.ndarray, np.ndarray] | None = None
        d: int | None = None
        for t, y in enumerate(observations):
            if x_prev is None:
                x = checked_particles(model.initial(rng, n), n, "initial()", t)
                d = x.shape[1]
            else:
                x = checked_particles(model.transition(rng, t, x_prev), n, "transition()", t, d)
            if limits is None and self.bounds is not None:
                limits = _as_bounds(self.bounds, x.shape[1])
            if limits is not None:  # the motion model's draws obey the bounds too
                x = apply_bounds(x.copy(), *limits, mode=self.boundary)
            result = anneal(lambda p, t=t, y=y: model.log_likelihood(t, p, y), x,
                            self.noise_std, self.n_layers, self.survival_rate,
                            bounds=self.bounds, variance_decay=self.variance_decay,
                            boundary=self.boundary, resampling=self.resampling, rng=rng)
            W = result.weights
            mean, cov = weighted_mean_cov(result.particles, W)
            with np.errstate(divide="ignore"):
                log_w = np.log(W)
            yield FilterStep(t=t, particles=result.particles, log_weights=log_w,
                             ess=1.0 / float(W @ W), resampled=True, log_evidence=np.nan,
                             mean=mean, cov=cov, ancestors=ancestors,
                             extra={"best": result.best, "betas": result.betas,
                                    "best_log_likelihood": result.best_log_likelihood})
            ancestors = scheme(W, rng, n)
            x_prev = result.particles[ancestors]

    def run(self, observations: Iterable[Any], keep_history: bool = False) -> FilterResult:
        """Filter a whole sequence; ``result.extra`` has ``best`` (T, d) and ``betas``."""
        return collect(self.iterate(observations), self.model, keep_history,
                       extra_keys=("best", "betas", "best_log_likelihood"))
