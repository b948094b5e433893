import numpy as np
import pytest

from pfmocap.errors import DegenerateWeightsError, InputError, ModelError
from pfmocap.smc import ParticleFilter, StateSpaceModel

from .conftest import linear_gaussian_1d

N_RUNS = 20


@pytest.fixture(params=[False, True], ids=["bootstrap", "optimal"])
def use_proposal(request):
    return request.param


def test_filtered_means_agree_with_kalman_within_monte_carlo_error(linear_case, use_proposal):
    model, y, exact = linear_case
    runs = [ParticleFilter(model, 2000, use_proposal=use_proposal, seed=s).run(y)
            for s in range(N_RUNS)]
    means = np.array([r.mean for r in runs])                  # (runs, T, d)
    mc_sd = means.std(axis=0, ddof=1)
    bias_z = (means.mean(axis=0) - exact.mean) / (mc_sd / np.sqrt(N_RUNS))
    assert np.abs(bias_z).max() < 5.5, "filtered means are biased against the Kalman filter"
    # and the Monte-Carlo error itself is small against the posterior spread
    relative_error = mc_sd / np.sqrt(np.einsum("tii->ti", exact.cov))
    assert np.median(relative_error) < 0.1 and relative_error.max() < 0.5
    # the filter's own covariance estimates the posterior covariance too
    cov_error = np.abs(np.mean([r.cov for r in runs], axis=0) - exact.cov) / exact.cov.max()
    assert np.median(cov_error) < 0.02 and cov_error.max() < 0.25


def test_log_evidence_within_half_a_nat_of_kalman(linear_case, use_proposal):
    model, y, exact = linear_case
    for seed in range(4):
        res = ParticleFilter(model, 5000, use_proposal=use_proposal, seed=seed).run(y)
        assert abs(res.log_evidence - exact.log_evidence) < 0.5
        np.testing.assert_allclose(res.log_evidence_increments.sum(), res.log_evidence)


def test_optimal_proposal_has_higher_ess_than_bootstrap(linear_case):
    model, y, _ = linear_case
    boot = ParticleFilter(model, 2000, use_proposal=False, seed=1).run(y)
    optimal = ParticleFilter(model, 2000, use_proposal=True, seed=1).run(y)
    assert optimal.ess[1:].mean() > 1.2 * boot.ess[1:].mean()
    assert optimal.resampled.sum() <= boot.resampled.sum()


def test_same_seed_reproduces_a_run_exactly():
    model = linear_gaussian_1d()
    _, y = model.simulate(np.random.default_rng(0), 30)
    a = ParticleFilter(model, 500, seed=3).run(y)
    b = ParticleFilter(model, 500, seed=3).run(y)
    c = ParticleFilter(model, 500, seed=4).run(y)
    assert np.array_equal(a.mean, b.mean) and a.log_evidence == b.log_evidence
    assert not np.array_equal(a.mean, c.mean)


def test_resampling_follows_the_ess_threshold():
    model = linear_gaussian_1d()
    _, y = model.simulate(np.random.default_rng(0), 40)
    never = ParticleFilter(model, 300, ess_threshold=0.0, use_proposal=False).run(y)
    always = ParticleFilter(model, 300, ess_threshold=1.0, use_proposal=False).run(y)
    half = ParticleFilter(model, 300, ess_threshold=0.5, use_proposal=False).run(y)
    assert not never.resampled.any() and always.resampled.all()
    np.testing.assert_array_equal(half.resampled, half.ess < 150)


def test_iterate_gives_particles_weights_and_ancestors():
    model = linear_gaussian_1d()
    _, y = model.simulate(np.random.default_rng(0), 10)
    steps = list(ParticleFilter(model, 200, ess_threshold=1.0, use_proposal=False).iterate(y))
    assert [s.t for s in steps] == list(range(10))
    for prev, step in zip(steps, steps[1:], strict=False):
        assert step.particles.shape == (200, 1)
        np.testing.assert_allclose(step.weights.sum(), 1.0)
        np.testing.assert_allclose(step.mean, step.weights @ step.particles)
        assert step.ancestors.shape == (200,) and step.ancestors.max() < 200
        assert prev.resampled


class _Huge(StateSpaceModel):
    """Log-likelihoods of about -10⁴ per particle."""

    def initial(self, rng, n):
        return rng.normal(size=(n, 2))

    def transition(self, rng, t, x_prev):
        return x_prev + 0.1 * rng.normal(size=x_prev.shape)

    def log_likelihood(self, t, x, y):
        return -1e4 - 50.0 * np.sum((x - y) ** 2, axis=1)


def test_likelihoods_of_minus_ten_thousand_give_finite_estimates():
    res = ParticleFilter(_Huge(), 1000).run(np.zeros((20, 2)))
    assert np.isfinite(res.mean).all() and np.isfinite(res.ess).all()
    assert np.isfinite(res.log_evidence) and res.log_evidence < -2e5


class _Impossible(_Huge):
    def log_likelihood(self, t, x, y):
        return np.full(x.shape[0], -np.inf if t == 3 else 0.0)


def test_all_weights_zero_raises_naming_the_time_step():
    with pytest.raises(DegenerateWeightsError, match="t = 3"):
        ParticleFilter(_Impossible(), 100).run(np.zeros((6, 2)))


class _WrongShape(_Huge):
    def log_likelihood(self, t, x, y):
        return np.zeros((x.shape[0], 2))


class _NanLikelihood(_Huge):
    def log_likelihood(self, t, x, y):
        return np.where(x[:, 0] > 0, np.nan, 0.0)


class _ProposalOnly(_Huge):
    def proposal(self, rng, t, x_prev, y):
        return x_prev


@pytest.mark.parametrize("model, message", [
    (_WrongShape(), r"log_likelihood\(\) returned shape \(100, 2\) at t = 0"),
    (_NanLikelihood(), r"log_likelihood\(\) returned NaN"),
    (_ProposalOnly(), r"log_proposal and log_transition"),
])
def test_a_broken_model_gets_a_clear_model_error(model, message):
    with pytest.raises(ModelError, match=message):
        ParticleFilter(model, 100).run(np.zeros((3, 2)))


def test_bad_settings_raise_input_errors():
    model = linear_gaussian_1d()
    for kwargs in ({"n_particles": 0}, {"ess_threshold": 1.5}, {"resampling": "bogus"}):
        with pytest.raises(InputError):
            ParticleFilter(model, **{"n_particles": 10, **kwargs})
    with pytest.raises(InputError, match="empty"):
        ParticleFilter(model, 10).run([])
    with pytest.raises(ModelError, match="no proposal"):
        ParticleFilter(_Huge(), 10, use_proposal=True)
