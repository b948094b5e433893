"""Offline smoothing against the exact Kalman smoother, and on a tracked-like sequence."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pfmocap.body import load_body_model
from pfmocap.errors import InputError
from pfmocap.smc.kalman import KalmanFilter
from pfmocap.tracking.smoothing import (
    continuous_rotation_vectors,
    smooth_series,
    smooth_states,
)


def test_every_column_is_the_rts_smoother_of_the_kalman_reference():
    rng = np.random.default_rng(0)
    fps, sd, acceleration = 30.0, 0.05, 4.0
    values = np.cumsum(rng.normal(0, 0.02, (50, 3)), axis=0) + rng.normal(0, sd, (50, 3))
    smoothed = smooth_series(values, fps, sd, acceleration)
    dt = 1 / fps
    F = [[1, dt], [0, 1]]
    Q = acceleration * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
    for column in range(3):
        # the same model and prior: x₀ ~ N((y₀, 0), diag(R, 100 R / dt²)), then y₀ observed
        P0 = np.diag([sd ** 2, 1e2 * sd ** 2 / dt ** 2])
        kf = KalmanFilter(F, Q, [[1.0, 0.0]], [[sd ** 2]], [values[0, column], 0.0], P0)
        mean, _ = kf.run(values[:, column, None]).smooth()
        np.testing.assert_allclose(smoothed[:, column], mean[:, 0], atol=1e-9)


def test_smoothing_brings_noisy_states_nearer_the_truth():
    model = load_body_model("pca")
    skeleton = model.skeleton
    t = np.arange(90) / 60.0
    truth = np.tile(model.skeleton.layout.clip(np.zeros(skeleton.layout.size)), (90, 1))
    truth[:, 0] = 0.8 * t  # walking along x
    elbow = skeleton.dof_indices(["l_elbow"])
    truth[:, elbow] = 0.6 + 0.4 * np.sin(2 * np.pi * t)[:, None]
    truth = skeleton.layout.clip(truth)
    rng = np.random.default_rng(1)
    scale = np.where(np.arange(skeleton.layout.size) < 3, 0.02, 0.05)
    noisy = skeleton.layout.clip(truth + rng.normal(0, 1, truth.shape) * scale)
    smoothed = smooth_states(skeleton, noisy, 60.0)
    joints = skeleton.joint_positions
    before = np.linalg.norm(joints(noisy) - joints(truth), axis=-1).mean()
    after = np.linalg.norm(joints(smoothed) - joints(truth), axis=-1).mean()
    assert after < 0.7 * before, (before, after)
    assert np.all(smoothed >= skeleton.layout.lower) and np.all(smoothed <= skeleton.layout.upper)
    with pytest.raises(InputError, match="states"):
        smooth_states(skeleton, noisy[:, :5], 60.0)


def test_rotation_vectors_stay_on_one_side_of_pi():
    angles = np.linspace(np.pi - 0.3, np.pi + 0.3, 13)  # a turn about z through π
    rotations = Rotation.from_rotvec(angles[:, None] * [0, 0, 1.0])
    vectors = rotations.as_rotvec()  # scipy wraps to |θ| ≤ π: a jump halfway
    assert np.abs(np.diff(vectors[:, 2])).max() > 6
    continuous = continuous_rotation_vectors(vectors)
    assert np.abs(np.diff(continuous[:, 2])).max() < 0.06
    same = Rotation.from_rotvec(continuous) * rotations.inv()
    np.testing.assert_allclose(same.magnitude(), 0, atol=1e-9)


def test_pieces_between_breaks_are_smoothed_apart():
    rng = np.random.default_rng(2)
    values = np.cumsum(rng.normal(0, 0.02, (40, 2)), axis=0)
    values[25:, 0] += 3.0  # a jump in the first column
    breaks = np.zeros(values.shape, dtype=bool)
    breaks[25, 0] = True
    smoothed = smooth_series(values, 60.0, breaks=breaks)
    np.testing.assert_allclose(smoothed[:25, 0], smooth_series(values[:25, :1], 60.0)[:, 0])
    np.testing.assert_allclose(smoothed[25:, 0], smooth_series(values[25:, :1], 60.0)[:, 0])
    np.testing.assert_allclose(smoothed[:, 1], smooth_series(values[:, 1:], 60.0)[:, 0])
    with pytest.raises(InputError, match="breaks"):
        smooth_series(values, 60.0, breaks=breaks[:, :1])


def test_a_jump_of_a_shoulder_to_near_pi_survives_smoothing():
    # 01_01 over 5 s (realistic): the tracker moved the left shoulder from (0, 1.9, 0) to
    # a rotation of 3.14 rad; kept on the far side of π and clipped to the limits, the
    # smoothed arm had turned elsewhere (the error 35 → 52 mm)
    model = load_body_model("pca")
    skeleton = model.skeleton
    states = np.tile(skeleton.layout.clip(np.zeros(skeleton.layout.size)), (60, 1))
    shoulder = skeleton.dof_indices(["l_shoulder"])
    rng = np.random.default_rng(4)
    states[:30, shoulder] = [0.0, 1.9, 0.0]
    states[30:, shoulder] = [1.05, -1.56, -2.51]
    states[:, shoulder] += rng.normal(0, 0.01, (60, 3))
    states = skeleton.layout.clip(states)
    smoothed = smooth_states(skeleton, states, 60.0)
    turned = Rotation.from_rotvec(smoothed[:, shoulder]) \
        * Rotation.from_rotvec(states[:, shoulder]).inv()
    assert turned.magnitude().max() < 0.05, turned.magnitude().max()
