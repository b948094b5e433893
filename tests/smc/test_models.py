import numpy as np
from scipy.stats import multivariate_normal

from .conftest import linear_gaussian_4d


def test_optimal_proposal_weight_is_the_predictive_density_whatever_is_drawn():
    model = linear_gaussian_4d()
    rng = np.random.default_rng(0)
    x_prev = rng.normal(size=(5, 4))
    y = np.array([0.3, -1.2])
    x = model.proposal(rng, 1, np.repeat(x_prev, 200, axis=0), y)
    prev = np.repeat(x_prev, 200, axis=0)
    weight = (model.log_likelihood(1, x, y) + model.log_transition(1, x, prev)
              - model.log_proposal(1, x, prev, y))
    Q, H, R = model.process.cov, model.H, model.noise.cov
    for i, xp in enumerate(x_prev):
        predictive = multivariate_normal(H @ model.F @ xp, H @ Q @ H.T + R).logpdf(y)
        np.testing.assert_allclose(weight[i * 200:(i + 1) * 200], predictive, atol=1e-9)


def test_densities_match_scipy():
    model = linear_gaussian_4d()
    rng = np.random.default_rng(1)
    x, x_prev, y = rng.normal(size=(50, 4)), rng.normal(size=(50, 4)), rng.normal(size=2)
    np.testing.assert_allclose(model.log_likelihood(0, x, y),
                               multivariate_normal(np.zeros(2), model.noise.cov).logpdf(
                                   y - x @ model.H.T))
    np.testing.assert_allclose(model.log_transition(1, x, x_prev),
                               multivariate_normal(np.zeros(4), model.process.cov).logpdf(
                                   x - x_prev @ model.F.T))


def test_transition_has_the_model_moments():
    model = linear_gaussian_4d()
    x_prev = np.ones((200_000, 4))
    x = model.transition(np.random.default_rng(2), 1, x_prev)
    np.testing.assert_allclose(x.mean(axis=0), model.F @ np.ones(4), atol=0.01)
    np.testing.assert_allclose(np.cov(x.T), model.process.cov, atol=0.01)
