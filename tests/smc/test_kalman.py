"""The Kalman filter and RTS smoother against brute-force conditioning of the joint Gaussian."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from pfmocap.errors import InputError
from pfmocap.smc import KalmanFilter

from .conftest import linear_gaussian_4d

T = 8


def joint_moments(model, T):
    """Mean and covariance of the stacked state path (T·d) and observations (T·k)."""
    F, Q, H, R = model.F, model.process.cov, model.H, model.noise.cov
    d, k = F.shape[0], H.shape[0]
    # x_t = F^t x_0 + Σ_{s≤t} F^{t-s} v_s  →  x = A [x_0, v_1..v_T-1]
    A = np.zeros((T * d, T * d))
    for t in range(T):
        for s in range(t + 1):
            A[t * d:(t + 1) * d, s * d:(s + 1) * d] = np.linalg.matrix_power(F, t - s)
    noise_cov = np.kron(np.eye(T), Q)
    noise_cov[:d, :d] = model.prior.cov
    mean_x = A @ np.concatenate([model.m0, np.zeros((T - 1) * d)])
    cov_x = A @ noise_cov @ A.T
    big_H = np.kron(np.eye(T), H)
    return mean_x, cov_x, big_H @ mean_x, big_H @ cov_x @ big_H.T + np.kron(np.eye(T), R), \
        cov_x @ big_H.T, d, k


def condition(mean_x, mean_y, cov_xy, cov_y, y):
    gain = np.linalg.solve(cov_y, cov_xy.T).T
    return mean_x + gain @ (y - mean_y), gain


@pytest.fixture(scope="module")
def case():
    model = linear_gaussian_4d()
    _, y = model.simulate(np.random.default_rng(3), T)
    return model, y, model.kalman_filter().run(y)


def test_log_evidence_equals_the_joint_gaussian_density(case):
    model, y, res = case
    _, _, mean_y, cov_y, _, _, _ = joint_moments(model, T)
    expected = multivariate_normal(mean_y, cov_y).logpdf(y.reshape(-1))
    assert res.log_evidence == pytest.approx(expected, rel=1e-10)


def test_filtered_means_equal_conditioning_on_the_past(case):
    model, y, res = case
    mean_x, cov_x, mean_y, cov_y, cov_xy, d, k = joint_moments(model, T)
    for t in range(T):
        past = slice(0, (t + 1) * k)
        rows = slice(t * d, (t + 1) * d)
        m, gain = condition(mean_x[rows], mean_y[past], cov_xy[rows, past], cov_y[past, past],
                            y[: t + 1].reshape(-1))
        np.testing.assert_allclose(res.mean[t], m, atol=1e-10)
        np.testing.assert_allclose(res.cov[t], cov_x[rows, rows] - gain @ cov_xy[rows, past].T,
                                   atol=1e-10)


def test_rts_smoother_equals_conditioning_on_everything(case):
    model, y, res = case
    mean_x, cov_x, mean_y, cov_y, cov_xy, d, _ = joint_moments(model, T)
    smoothed, gain = condition(mean_x, mean_y, cov_xy, cov_y, y.reshape(-1))
    smoothed_cov = cov_x - gain @ cov_xy.T
    mean_s, cov_s = res.smooth()
    np.testing.assert_allclose(mean_s.reshape(-1), smoothed, atol=1e-9)
    for t in range(T):
        rows = slice(t * d, (t + 1) * d)
        np.testing.assert_allclose(cov_s[t], smoothed_cov[rows, rows], atol=1e-9)


def test_missing_observation_is_a_prediction(case):
    model, y, _ = case
    gappy = [None if t == 3 else y[t] for t in range(T)]
    res = model.kalman_filter().run(gappy)
    np.testing.assert_allclose(res.mean[3], res.predicted_mean[3])
    assert res.log_evidence_increments[3] == 0.0


def test_bad_matrices_raise():
    with pytest.raises(InputError, match="Q must have shape"):
        KalmanFilter(np.eye(2), np.eye(3), np.eye(2), np.eye(2), np.zeros(2), np.eye(2))
    with pytest.raises(InputError, match="empty"):
        KalmanFilter(1.0, 1.0, 1.0, 1.0, 0.0, 1.0).run([])
