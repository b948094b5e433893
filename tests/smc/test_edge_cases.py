"""Regressions for edge cases found in review: extreme weights, huge penalties, dead particles."""

import numpy as np
import pytest

from pfmocap.errors import DegenerateWeightsError, InputError
from pfmocap.smc import (
    SCHEMES,
    AnnealedParticleFilter,
    ParticleFilter,
    StateSpaceModel,
    anneal,
    backward_smoothing,
    effective_sample_size,
    resample,
)
from pfmocap.smc.resampling import offspring_counts
from pfmocap.smc.weights import weighted_mean_cov

from .conftest import linear_gaussian_1d


@pytest.mark.parametrize("scale", [1e-309, 1e-200, 1e200, 1e307])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_weights_near_the_ends_of_the_float_range(scheme, scale):
    w = np.array([1.0, 1.0, 2.0]) * scale
    rng = np.random.default_rng(0)
    counts = np.mean([offspring_counts(resample(w, scheme, rng, n=4), 3) for _ in range(2000)],
                     axis=0)
    np.testing.assert_allclose(counts, [1.0, 1.0, 2.0], atol=0.1)
    assert effective_sample_size(w) == pytest.approx(16 / 6)


def test_huge_finite_penalties_do_not_hang_annealing():
    def penalised(x):
        return np.where(x[:, 0] > 1.5, -1e160, -np.sum(x**2, axis=1))

    start = np.random.default_rng(0).normal(0.0, 2.0, (200, 2))
    result = anneal(penalised, start, 0.3, n_layers=5, seed=0)
    assert np.isfinite(result.best).all() and result.best[0] <= 1.5
    flat = anneal(lambda x: np.full(x.shape[0], -1e297), start, 0.3, n_layers=3, seed=0)
    assert np.isfinite(flat.weights).all()
    with pytest.raises(DegenerateWeightsError, match=r"\+inf"):
        anneal(lambda x: np.where(x[:, 0] > 0, np.inf, 0.0), start, 0.3, n_layers=2)


class _PositiveWalk(StateSpaceModel):
    """A uniform random walk observed only through the constraint x > 0."""

    def initial(self, rng, n):
        return rng.uniform(-1.0, 1.0, (n, 1))

    def transition(self, rng, t, x_prev):
        return x_prev + rng.uniform(-1.0, 1.0, x_prev.shape)

    def log_likelihood(self, t, x, y):
        return np.where(x[:, 0] > 0, 0.0, -np.inf)

    def log_transition(self, t, x, x_prev):
        return np.where(np.abs(x[:, 0] - x_prev[:, 0]) <= 1.0, -np.log(2.0), -np.inf)


def test_marginal_smoother_survives_dead_unreachable_particles():
    res = ParticleFilter(_PositiveWalk(), 300, ess_threshold=0.0, seed=0).run(
        np.zeros(4), keep_history=True)
    smoothed = backward_smoothing(res, "marginal")
    assert np.isfinite(smoothed.mean).all() and (smoothed.mean > 0).all()


def test_covariance_is_accurate_when_the_first_particle_is_far_and_weightless():
    rng = np.random.default_rng(1)
    x = np.vstack([[1e6], rng.normal(5.0, 1e-3, (999, 1))])
    W = np.r_[1e-20, np.full(999, 1.0)]
    W /= W.sum()
    mean, cov = weighted_mean_cov(x, W)
    expected = np.cov(x.T, aweights=W, bias=True)
    assert cov[0, 0] == pytest.approx(expected, rel=1e-6)


def test_one_dimensional_observations_may_be_scalars():
    model = linear_gaussian_1d()
    _, y = model.simulate(np.random.default_rng(0), 20)
    flat = y[:, 0]
    for use_proposal in (False, True):
        a = ParticleFilter(model, 200, seed=1, use_proposal=use_proposal).run(flat)
        b = ParticleFilter(model, 200, seed=1, use_proposal=use_proposal).run(y)
        np.testing.assert_array_equal(a.mean, b.mean)


def test_annealed_filter_checks_and_bounds():
    model = linear_gaussian_1d()
    with pytest.raises(InputError, match="at least 2"):
        AnnealedParticleFilter(model, n_particles=1)
    y = np.full((5, 1), 0.5)
    res = AnnealedParticleFilter(model, 300, n_layers=1, bounds=(0.0, 1.0), seed=0).run(
        y, keep_history=True)
    assert all(((s.particles >= 0) & (s.particles <= 1)).all() for s in res.history)
    with pytest.raises(InputError, match="not filtering weights"):
        backward_smoothing(res)
