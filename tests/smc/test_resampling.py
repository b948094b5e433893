import numpy as np
import pytest

from pfmocap.errors import PfmocapError
from pfmocap.smc import SCHEMES, resample
from pfmocap.smc.resampling import offspring_counts

N_DRAWS = 4000


@pytest.fixture(scope="module")
def weights():
    rng = np.random.default_rng(5)
    w = rng.gamma(0.5, size=40)
    w[[3, 17]] = 0.0  # particles that must never be chosen
    return w / w.sum()


@pytest.fixture(scope="module")
def counts(weights):
    """Offspring counts (N_DRAWS, N) of every scheme on the same weights."""
    rng = np.random.default_rng(11)
    return {
        scheme: np.array([offspring_counts(resample(weights, scheme, rng), weights.size)
                          for _ in range(N_DRAWS)])
        for scheme in SCHEMES
    }


@pytest.mark.parametrize("scheme", SCHEMES)
def test_offspring_counts_average_to_n_times_weight(scheme, weights, counts):
    c = counts[scheme]
    n = weights.size
    assert (c.sum(axis=1) == n).all()
    expected = n * weights
    standard_error = np.sqrt(np.maximum(c.var(axis=0), 0.05) / N_DRAWS)
    z = (c.mean(axis=0) - expected) / standard_error
    assert np.abs(z).max() < 4.5, f"{scheme}: biased offspring counts, max |z| = {np.abs(z).max()}"


@pytest.mark.parametrize("scheme", SCHEMES)
def test_zero_weight_particles_are_never_chosen(scheme, counts):
    assert counts[scheme][:, [3, 17]].sum() == 0


@pytest.mark.parametrize("scheme", ["residual", "stratified", "systematic"])
def test_lower_variance_than_multinomial(scheme, counts):
    assert counts[scheme].var(axis=0).sum() < 0.75 * counts["multinomial"].var(axis=0).sum()


@pytest.mark.parametrize("scheme", ["residual", "stratified", "systematic"])
def test_counts_stay_within_one_of_expectation_where_theory_says(scheme, weights, counts):
    # residual and systematic never give fewer than floor(N w) offspring
    if scheme != "stratified":
        assert (counts[scheme] >= np.floor(weights.size * weights) - 1e-9).all()
    if scheme == "systematic":
        assert (counts[scheme] <= np.ceil(weights.size * weights) + 1e-9).all()


@pytest.mark.parametrize("scheme", SCHEMES)
def test_degenerate_and_uniform_weights(scheme):
    rng = np.random.default_rng(0)
    one_hot = np.zeros(1000)
    one_hot[617] = 1.0
    assert (resample(one_hot, scheme, rng) == 617).all()
    idx = resample(np.ones(1000), scheme, rng)
    assert idx.min() >= 0 and idx.max() < 1000
    if scheme != "multinomial":
        assert np.array_equal(np.sort(idx), np.arange(1000))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_unnormalised_weights_and_draw_count(scheme):
    w = np.random.default_rng(3).random(50) * 1e-200
    idx = resample(w, scheme, rng=np.random.default_rng(1), n=123)
    assert idx.shape == (123,) and idx.min() >= 0 and idx.max() < 50


@pytest.mark.parametrize("scheme", SCHEMES)
def test_same_seed_same_ancestors(scheme):
    w = np.random.default_rng(4).random(10_000)
    assert np.array_equal(resample(w, scheme, rng=7), resample(w, scheme, rng=7))


def test_matches_inverse_cdf_by_searchsorted():
    # systematic resampling is the inverse CDF at (i + u) / N: compare with numpy's search
    w = np.random.default_rng(9).random(100_000)
    u = np.random.default_rng(2).random()
    expected = np.searchsorted(np.cumsum(w) / w.sum(), (np.arange(w.size) + u) / w.size,
                               side="right")
    got = resample(w, "systematic", rng=np.random.default_rng(2))
    assert np.mean(got == expected) > 0.9999


@pytest.mark.parametrize("bad", [[1.0, -1.0], [np.nan, 1.0], [0.0, 0.0], [], [[1.0]]])
def test_bad_weights_raise_clear_errors(bad):
    with pytest.raises(PfmocapError):
        resample(np.array(bad))


def test_unknown_scheme_names_the_choices():
    with pytest.raises(PfmocapError, match="systematic"):
        resample(np.ones(3), "bogus")
