"""Linear-Gaussian models with exact answers, shared by the smc tests."""

import numpy as np
import pytest

from pfmocap.smc.models import LinearGaussianModel


def linear_gaussian_1d() -> LinearGaussianModel:
    """A stable AR(1) state observed in unit noise."""
    return LinearGaussianModel([[0.9]], [[1.0]], [[1.0]], [[1.0]], [0.0], [[1.0]])


def linear_gaussian_4d() -> LinearGaussianModel:
    """Two damped rotations, correlated process noise, two mixed observations."""
    F = np.array([[0.9, 0.1, 0, 0], [-0.1, 0.9, 0, 0], [0, 0, 0.8, 0.2], [0, 0, -0.2, 0.8]])
    Q = 0.5 * np.eye(4) + 0.1
    H = np.array([[1.0, 0, 0.5, 0], [0, 1.0, 0, 0.5]])
    return LinearGaussianModel(F, Q, H, 2.0 * np.eye(2), np.zeros(4), np.eye(4))


@pytest.fixture(params=["1d", "4d"])
def linear_case(request):
    """(model, observations (T, k), exact Kalman result) for T = 50."""
    model = linear_gaussian_1d() if request.param == "1d" else linear_gaussian_4d()
    _, y = model.simulate(np.random.default_rng(2024), 50)
    return model, y, model.kalman_filter().run(y)
