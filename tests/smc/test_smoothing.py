"""Particle smoothers against the Rauch–Tung–Striebel smoother."""

import numpy as np
import pytest

from pfmocap.errors import InputError, ModelError
from pfmocap.smc import ParticleFilter, backward_smoothing

from .test_filter import _Huge


@pytest.fixture(scope="module", params=["1d", "4d"])
def smoothing_case(request):
    from .conftest import linear_gaussian_1d, linear_gaussian_4d

    model = linear_gaussian_1d() if request.param == "1d" else linear_gaussian_4d()
    _, y = model.simulate(np.random.default_rng(7), 50)
    rts_mean, rts_cov = model.kalman_filter().run(y).smooth()
    res = ParticleFilter(model, 600, use_proposal=True, seed=0).run(y, keep_history=True)
    return res, rts_mean, np.sqrt(np.einsum("tii->ti", rts_cov)), rts_cov


@pytest.mark.parametrize("method", ["marginal", "simulation"])
def test_particle_smoother_matches_rts(smoothing_case, method):
    res, rts_mean, rts_sd, rts_cov = smoothing_case
    smoothed = backward_smoothing(res, method, n_trajectories=300)
    smoother_error = np.sqrt(np.mean(((smoothed.mean - rts_mean) / rts_sd) ** 2))
    assert smoother_error < 0.2  # in units of the smoothed posterior's standard deviation
    # the filter alone is far from the smoothed answer, so this is no accident
    filter_error = np.sqrt(np.mean(((res.mean - rts_mean) / rts_sd) ** 2))
    assert filter_error > 2.5 * smoother_error
    rel_cov = np.abs(smoothed.cov - rts_cov) / rts_cov.max()
    assert np.median(rel_cov) < 0.08


def test_simulation_returns_whole_trajectories(smoothing_case):
    res = smoothing_case[0]
    s = backward_smoothing(res, "simulation", n_trajectories=17, seed=1)
    assert s.trajectories.shape == (17, 50, res.mean.shape[1])
    again = backward_smoothing(res, "simulation", n_trajectories=17, seed=1)
    assert np.array_equal(s.trajectories, again.trajectories)


def test_smoothing_needs_history_and_transition_density():
    from .conftest import linear_gaussian_1d

    y = np.zeros((5, 1))
    with pytest.raises(InputError, match="keep_history=True"):
        backward_smoothing(ParticleFilter(linear_gaussian_1d(), 50).run(y))
    with pytest.raises(ModelError, match="log_transition"):
        backward_smoothing(ParticleFilter(_Huge(), 50).run(np.zeros((5, 2)),
                                          keep_history=True))
    with pytest.raises(InputError, match="unknown smoother"):
        backward_smoothing(ParticleFilter(linear_gaussian_1d(), 50).run(y, keep_history=True),
                           "bogus")
