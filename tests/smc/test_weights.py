import numpy as np
import pytest

from pfmocap.errors import DegenerateWeightsError, InputError, PfmocapError
from pfmocap.smc import Weights, effective_sample_size
from pfmocap.smc.weights import log_sum_exp, weighted_mean_cov


def test_log_weights_of_minus_ten_thousand_neither_underflow_nor_nan():
    lw = np.array([-1e4, -1e4 - 1.0, -1e4 - 2.0, -np.inf])
    w = Weights.from_log(lw)
    expected = np.exp([0.0, -1.0, -2.0, -np.inf])
    np.testing.assert_allclose(w.W, expected / expected.sum())
    assert np.isfinite(w.log_sum)
    np.testing.assert_allclose(w.log_sum, -1e4 + np.log(expected.sum()))
    assert w.W[-1] == 0.0 and w.log_W[-1] == -np.inf


def test_all_minus_inf_raises_a_pfmocap_error_naming_the_place():
    with pytest.raises(DegenerateWeightsError, match="every one of the 3 particles.*t = 7"):
        Weights.from_log(np.full(3, -np.inf), where=" at t = 7")


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_plus_inf_log_weight_raises(bad):
    with pytest.raises(PfmocapError):
        Weights.from_log(np.array([0.0, bad]))


def test_effective_sample_size_is_one_over_sum_of_squares():
    w = np.array([0.5, 0.25, 0.125, 0.125])
    assert effective_sample_size(w) == pytest.approx(1.0 / np.sum(w**2))
    assert effective_sample_size(3.0 * w) == pytest.approx(1.0 / np.sum(w**2))
    assert effective_sample_size(np.log(w), log=True) == pytest.approx(1.0 / np.sum(w**2))
    assert effective_sample_size(np.ones(10)) == pytest.approx(10.0)
    assert effective_sample_size(np.eye(10)[3]) == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [[], [1.0, -0.1], [np.nan, 1.0], [0.0, 0.0]])
def test_bad_weights_raise(bad):
    with pytest.raises(PfmocapError):
        effective_sample_size(np.array(bad))


def test_log_sum_exp_matches_scipy():
    from scipy.special import logsumexp

    a = np.random.default_rng(0).normal(-500.0, 300.0, 1000)
    assert log_sum_exp(a) == pytest.approx(logsumexp(a))
    assert log_sum_exp(np.full(2, -np.inf)) == -np.inf


def test_weighted_mean_and_cov_match_numpy():
    rng = np.random.default_rng(1)
    x, w = rng.normal(size=(500, 3)), rng.random(500)
    w /= w.sum()
    mean, cov = weighted_mean_cov(x, w)
    np.testing.assert_allclose(mean, np.average(x, axis=0, weights=w))
    np.testing.assert_allclose(cov, np.cov(x.T, aweights=w, bias=True))


def test_input_error_is_also_a_value_error():
    with pytest.raises(ValueError):
        Weights.from_log(np.zeros((2, 2)))
    assert issubclass(InputError, PfmocapError)
