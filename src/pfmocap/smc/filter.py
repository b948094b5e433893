"""Sequential importance resampling: the particle filter (thesis Algorithm 4)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pfmocap.errors import InputError, ModelError
from pfmocap.smc.model import (
    StateSpaceModel,
    check_proposal_methods,
    checked_log_density,
    checked_particles,
    has_proposal,
)
from pfmocap.smc.resampling import get_scheme
from pfmocap.smc.weights import Weights, weighted_mean_cov


@dataclass
class FilterStep:
    """One time step of a filter: the weighted sample of p(xₜ | y₀:ₜ) before resampling.

    ``ancestors`` index the previous step's particles that these descend from
    (None when the previous step did not resample); ``resampled`` says whether
    this step's sample was resampled before moving on to t + 1.
    """

    t: int
    particles: np.ndarray
    log_weights: np.ndarray
    ess: float
    resampled: bool
    log_evidence: float
    mean: np.ndarray
    cov: np.ndarray
    ancestors: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def weights(self) -> np.ndarray:
        """Normalised importance weights (N,)."""
        return np.exp(self.log_weights)

    @property
    def n_particles(self) -> int:
        """Number of particles N."""
        return self.particles.shape[0]


@dataclass
class FilterResult:
    """A filtered sequence: weighted means, covariances, ESS and the evidence estimate.

    ``history`` holds every :class:`FilterStep` (particles and weights) when the
    filter was run with ``keep_history=True``; smoothing
    (:func:`pfmocap.smc.backward_smoothing`) needs it.
    """

    mean: np.ndarray
    cov: np.ndarray
    ess: np.ndarray
    resampled: np.ndarray
    log_evidence: float
    log_evidence_increments: np.ndarray
    n_particles: int
    model: StateSpaceModel
    history: list[FilterStep] | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)


def collect(steps: Iterable[FilterStep], model: StateSpaceModel, keep_history: bool,
            extra_keys: tuple[str, ...] = ()) -> FilterResult:
    """Run a step iterator to the end and stack its estimates into a FilterResult."""
    means, covs, ess, resampled, increments = [], [], [], [], []
    extras: dict[str, list[Any]] = {key: [] for key in extra_keys}
    history: list[FilterStep] | None = [] if keep_history else None
    log_evidence = 0.0
    n = 0
    for step in steps:
        means.append(step.mean)
        covs.append(step.cov)
        ess.append(step.ess)
        resampled.append(step.resampled)
        increments.append(step.log_evidence - log_evidence)
        log_evidence = step.log_evidence
        n = step.n_particles
        for key in extra_keys:
            extras[key].append(step.extra[key])
        if history is not None:
            history.append(step)
    if not means:
        raise InputError("the observation sequence is empty; a filter needs at least one")
    return FilterResult(
        mean=np.array(means), cov=np.array(covs), ess=np.array(ess),
        resampled=np.array(resampled, dtype=bool), log_evidence=float(log_evidence),
        log_evidence_increments=np.array(increments), n_particles=n, model=model,
        history=history, extra={key: np.array(v) for key, v in extras.items()},
    )


def check_filter_settings(n_particles: int, resampling: str) -> None:
    """Validate the settings shared by every filter."""
    if int(n_particles) != n_particles or n_particles < 1:
        raise InputError(f"n_particles must be a positive integer, got {n_particles!r}")
    get_scheme(resampling)


class ParticleFilter:
    """Sequential importance resampling particle filter (bootstrap or with a proposal).

    Weights follow the general update w ∝ w · p(y|x) p(x|x') / π(x|x', y), kept
    in log space; with no proposal it is the bootstrap filter (π = transition).
    The sample is resampled when N_eff < ess_threshold · N, then weights reset
    to 1/N. ``use_proposal`` = None uses the model's proposal if it has one.
    """

    def __init__(self, model: StateSpaceModel, n_particles: int = 1000,
                 resampling: str = "systematic", ess_threshold: float = 0.5,
                 seed: int | np.random.Generator | None = 0,
                 use_proposal: bool | None = None) -> None:
        check_filter_settings(n_particles, resampling)
        if not 0.0 <= ess_threshold <= 1.0:
            raise InputError(f"ess_threshold is a fraction of N in [0, 1], got {ess_threshold}")
        if use_proposal is None:
            use_proposal = has_proposal(model)
        if use_proposal:
            if not has_proposal(model):
                raise ModelError(f"use_proposal=True but {type(model).__name__} has no proposal()")
            check_proposal_methods(model)
        self.model = model
        self.n_particles = int(n_particles)
        self.resampling = resampling
        self.ess_threshold = float(ess_threshold)
        self.seed = seed
        self.use_proposal = bool(use_proposal)

    def iterate(self, observations: Iterable[Any]) -> Iterator[FilterStep]:
        """Filter step by step, yielding a :class:`FilterStep` per observation."""
        model, n = self.model, self.n_particles
        rng = np.random.default_rng(self.seed)
        scheme = get_scheme(self.resampling)
        uniform_log_w = np.full(n, -np.log(n))
        log_w_prev = uniform_log_w
        x_prev: np.ndarray | None = None
        ancestors: np.ndarray | None = None
        log_evidence = 0.0
        d: int | None = None
        for t, y in enumerate(observations):
            if x_prev is None:
                x = checked_particles(model.initial(rng, n), n, "initial()", t)
                d = x.shape[1]
                increment = checked_log_density(
                    model.log_likelihood(t, x, y), n, "log_likelihood()", t)
            elif self.use_proposal:
                x = checked_particles(model.proposal(rng, t, x_prev, y), n, "proposal()", t, d)
                increment = (
                    checked_log_density(model.log_likelihood(t, x, y), n, "log_likelihood()", t)
                    + checked_log_density(
                        model.log_transition(t, x, x_prev), n, "log_transition()", t)
                    - checked_log_density(
                        model.log_proposal(t, x, x_prev, y), n, "log_proposal()", t)
                )
            else:
                x = checked_particles(model.transition(rng, t, x_prev), n, "transition()", t, d)
                increment = checked_log_density(
                    model.log_likelihood(t, x, y), n, "log_likelihood()", t)
            weights = Weights.from_log(log_w_prev + increment, where=f" at time step t = {t}")
            log_evidence += weights.log_sum
            mean, cov = weighted_mean_cov(x, weights.W)
            resample_now = weights.ess < self.ess_threshold * n
            yield FilterStep(t=t, particles=x, log_weights=weights.log_W, ess=weights.ess,
                             resampled=resample_now, log_evidence=log_evidence,
                             mean=mean, cov=cov, ancestors=ancestors)
            if resample_now:
                ancestors = scheme(weights.W, rng, n)
                x_prev = np.take(x, ancestors, axis=0)
                log_w_prev = uniform_log_w
            else:
                ancestors = None
                x_prev = x
                log_w_prev = weights.log_W

    def run(self, observations: Iterable[Any], keep_history: bool = False) -> FilterResult:
        """Filter a whole sequence; ``keep_history`` stores every step for smoothing."""
        return collect(self.iterate(observations), self.model, keep_history)
