"""The non-stationary growth model of Gordon, Salmond & Smith (1993): PF against the EKF."""

import numpy as np
import pytest

from pfmocap.smc import ParticleFilter
from pfmocap.smc.models import GrowthModel


@pytest.mark.parametrize("seed", range(3))
def test_particle_filter_beats_the_extended_kalman_filter(seed):
    model = GrowthModel()
    truth, y = model.simulate(np.random.default_rng(seed), 100)
    pf = ParticleFilter(model, 2000, seed=seed).run(y)
    ekf = model.extended_kalman_filter().run(y)
    pf_rmse = np.sqrt(np.mean((pf.mean - truth) ** 2))
    ekf_rmse = np.sqrt(np.mean((ekf.mean - truth) ** 2))
    assert np.isfinite(pf.log_evidence)
    assert pf_rmse < 0.6 * ekf_rmse, (pf_rmse, ekf_rmse)


def test_jacobians_match_finite_differences():
    x, h = np.array([1.7]), 1e-6
    for f, jac in ((GrowthModel.drift, GrowthModel.drift_jacobian),
                   (GrowthModel.measurement, GrowthModel.measurement_jacobian)):
        numeric = (f(3, x + h) - f(3, x - h)) / (2 * h)
        np.testing.assert_allclose(jac(3, x)[0], numeric, rtol=1e-6)
