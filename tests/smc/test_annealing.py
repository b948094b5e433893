import numpy as np
import pytest
from scipy.special import logsumexp

from pfmocap.errors import DegenerateWeightsError, InputError
from pfmocap.smc import AnnealedParticleFilter, ParticleFilter, anneal
from pfmocap.smc.annealing import apply_bounds, find_beta, survival_rate
from pfmocap.smc.models import LinearGaussianModel

DIM = 24
GLOBAL_MODE = np.full(DIM, 0.8)
DECOYS = 1.2 * np.random.default_rng(100).normal(size=(12, DIM))


def funnel_with_decoys(x):
    """A broad funnel into a narrow global peak, plus 12 narrow decoy peaks almost as high.

    log of a mixture: the global peak (σ 0.25, height e^10) and the decoys
    (σ 0.25, height e^8) dominate near their centres; the funnel (σ 1.5) leads
    from afar towards the global peak.
    """
    def bump(centre, sigma):
        return -np.sum((x - centre) ** 2, axis=1) / (2 * sigma**2)

    parts = [bump(GLOBAL_MODE, 1.5), bump(GLOBAL_MODE, 0.25) + 10.0]
    parts += [bump(c, 0.25) + 8.0 for c in DECOYS]
    return logsumexp(np.stack(parts, axis=1), axis=1)


@pytest.mark.parametrize("seed", range(3))
def test_annealing_finds_the_global_mode_where_importance_sampling_does_not(seed):
    n, layers = 500, 40
    rng = np.random.default_rng(seed)
    start = rng.normal(0.0, 2.0, (n, DIM))
    result = anneal(funnel_with_decoys, start, noise_std=1.0, n_layers=layers,
                    variance_decay=0.8, seed=seed)
    assert result.n_evaluations == n * layers
    # one importance-sampling step with the same number of likelihood evaluations
    samples = rng.normal(0.0, 2.0, (n * layers, DIM))
    ll = funnel_with_decoys(samples)
    is_best = samples[np.argmax(ll)]
    annealed_error = np.linalg.norm(result.best - GLOBAL_MODE)
    is_error = np.linalg.norm(is_best - GLOBAL_MODE)
    nearest_decoy = np.linalg.norm(DECOYS - GLOBAL_MODE, axis=1).min()
    assert annealed_error < 2.0 < nearest_decoy / 2  # inside the global peak
    assert is_error > 2 * annealed_error
    assert np.linalg.norm(result.mean - GLOBAL_MODE) < 2.0
    assert result.best_log_likelihood > ll.max()


def test_each_layer_hits_the_target_survival_rate():
    rng = np.random.default_rng(0)
    start = rng.normal(0.0, 2.0, (400, DIM))
    result = anneal(funnel_with_decoys, start, 0.5, n_layers=8, survival_rate=0.3, seed=1)
    np.testing.assert_allclose(result.survival_rates, 0.3, rtol=1e-6)
    assert result.betas.shape == (8,) and (result.betas > 0).all()
    np.testing.assert_allclose(result.weights.sum(), 1.0)


def test_find_beta_solves_the_survival_equation():
    ll = np.random.default_rng(2).normal(-1e4, 30.0, 5000)
    for target in (0.1, 0.5, 0.9):
        beta = find_beta(ll, target)
        assert survival_rate(ll, beta) == pytest.approx(target, rel=1e-6)
    # a flat likelihood survives whatever β, and a dead one is an error
    assert survival_rate(np.zeros(10), find_beta(np.zeros(10), 0.5)) == 1.0
    with pytest.raises(DegenerateWeightsError):
        find_beta(np.full(10, -np.inf), 0.5)


def test_same_seed_same_annealing():
    start = np.random.default_rng(0).normal(size=(200, DIM))
    a = anneal(funnel_with_decoys, start, 0.5, n_layers=5, seed=3)
    b = anneal(funnel_with_decoys, start, 0.5, n_layers=5, seed=3)
    assert np.array_equal(a.particles, b.particles) and np.array_equal(a.betas, b.betas)


@pytest.mark.parametrize("mode", ["reflect", "clip"])
def test_bounds_are_respected(mode):
    def ll(x):  # pulls particles hard against the upper bounds
        return 5.0 * np.sum(x, axis=1)

    lower, upper = np.array([-1.0, 0.0, -np.inf]), np.array([1.0, np.inf, 2.0])
    start = np.random.default_rng(0).uniform(-0.5, 0.5, (300, 3))
    result = anneal(ll, start, noise_std=3.0, n_layers=6, bounds=(lower, upper), boundary=mode)
    assert (result.particles >= lower).all() and (result.particles <= upper).all()


def test_reflection_mirrors_at_the_bounds():
    x = np.array([[1.25, -0.5, 3.0, 7.0], [-1.5, 0.25, -9.0, -3.0]])
    lower, upper = np.array([-1.0, 0.0, -np.inf, -np.inf]), np.array([1.0, np.inf, 2.0, np.inf])
    expected = np.array([[0.75, 0.5, 1.0, 7.0], [-0.5, 0.25, -9.0, -3.0]])
    np.testing.assert_allclose(apply_bounds(x.copy(), lower, upper, "reflect"), expected)
    far = apply_bounds(np.array([[5.3]]), np.array([0.0]), np.array([1.0]), "reflect")
    np.testing.assert_allclose(far, [[0.7]])  # folded back and forth until inside
    clipped = apply_bounds(x.copy(), lower, upper, "clip")
    np.testing.assert_allclose(clipped[0], [1.0, 0.0, 2.0, 7.0])


def test_adaptive_noise_scales_with_the_particle_spread():
    start = np.random.default_rng(0).normal(0.0, 2.0, (500, DIM))
    result = anneal(funnel_with_decoys, start, "adaptive", n_layers=20, seed=0)
    assert np.linalg.norm(result.best - GLOBAL_MODE) < np.linalg.norm(start.mean(0) - GLOBAL_MODE)
    with pytest.raises(InputError, match="adaptive"):
        anneal(funnel_with_decoys, start, "bogus")


@pytest.mark.parametrize("kwargs", [
    {"n_layers": 0}, {"survival_rate": 1.0}, {"variance_decay": 0.0},
    {"boundary": "wrap"}, {"bounds": (1.0, 0.0)}, {"noise_std": -1.0},
])
def test_bad_annealing_settings_raise(kwargs):
    start = np.zeros((10, 2))
    with pytest.raises(InputError):
        anneal(lambda x: -np.sum(x**2, 1), start, **{"noise_std": 0.1, **kwargs})


@pytest.mark.parametrize("noise_std", ["adaptive", 0.3])
def test_annealed_filter_beats_the_bootstrap_filter_on_a_sharp_likelihood(noise_std):
    # observations 100 times more precise than the motion: the bootstrap filter degenerates
    F = np.eye(4)
    model = LinearGaussianModel(F, 0.25 * np.eye(4), np.eye(4), 1e-4 * np.eye(4),
                                np.zeros(4), np.eye(4))
    truth, y = model.simulate(np.random.default_rng(1), 30)
    apf = AnnealedParticleFilter(model, n_particles=200, n_layers=10, noise_std=noise_std, seed=0)
    annealed = apf.run(y)
    boot = ParticleFilter(model, n_particles=2000, use_proposal=False, seed=0).run(y)
    kalman = model.kalman_filter().run(y)

    def rmse(m):
        return np.sqrt(np.mean((m - truth) ** 2))

    assert rmse(annealed.mean) < 0.5 * rmse(boot.mean)
    assert rmse(annealed.mean) < 3 * rmse(kalman.mean)
    assert np.isnan(annealed.log_evidence)
    assert annealed.extra["best"].shape == (30, 4) and annealed.extra["betas"].shape == (30, 10)
