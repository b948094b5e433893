"""Metrics against motions whose errors are known by construction."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pfmocap.body.skeletons import HUMANEVA_JOINTS, standard
from pfmocap.errors import InputError
from pfmocap.evaluate import (
    bone_length_spread_mm,
    jitter,
    joint_angle_errors_deg,
    motion_errors,
    procrustes_align,
    surface_distance_mm,
)


@pytest.fixture(scope="module")
def motion():
    skeleton = standard("expmap")
    states = np.random.default_rng(0).normal(0, 0.2, (6, skeleton.layout.size))
    return skeleton, states, skeleton.joint_positions(states)


def test_a_shifted_motion_has_that_error_and_no_aligned_error(motion):
    skeleton, _, truth = motion
    shifted = truth + np.array([0.03, 0.0, 0.04])  # 50 mm everywhere
    errors = motion_errors(shifted, truth, skeleton.joint_names)
    assert errors["mpjpe_mm"] == pytest.approx(50.0)
    assert errors["pa_mpjpe_mm"] == pytest.approx(0.0, abs=1e-9)
    assert errors["frames"] == 6 and errors["frames_over_100mm"] == 0
    assert set(errors["per_joint_mm"]) == set(HUMANEVA_JOINTS)


def test_procrustes_undoes_a_similarity(motion):
    _, _, truth = motion
    turn = Rotation.from_rotvec([0.3, -0.2, 1.1]).as_matrix()
    moved = 1.3 * truth @ turn.T + np.array([1.0, 2.0, -0.5])
    np.testing.assert_allclose(procrustes_align(moved, truth), truth, atol=1e-10)
    mirrored = truth * np.array([-1.0, 1.0, 1.0])  # a reflection is not a rotation
    assert np.abs(procrustes_align(mirrored, truth) - truth).max() > 0.01


def test_frames_over_100_mm_are_counted(motion):
    skeleton, _, truth = motion
    wrong = truth.copy()
    wrong[2] += np.array([0.2, 0.0, 0.0])
    errors = motion_errors(wrong, truth, skeleton.joint_names)
    assert errors["frames_over_100mm"] == 1 and errors["rate_over_100mm"] == pytest.approx(1 / 6)
    assert errors["per_frame_mm"][2] == pytest.approx(200.0)


def test_joint_angles_by_hand(motion):
    skeleton, states, _ = motion
    turned = states.copy()
    knee = skeleton.layout.index("l_knee.flex")
    turned[:, knee] += np.radians(10.0)
    angles = joint_angle_errors_deg(skeleton, turned, states)
    np.testing.assert_allclose(angles[:, skeleton.joint_index("l_knee")], 10.0, atol=1e-6)
    others = np.delete(angles, skeleton.joint_index("l_knee"), axis=1)
    assert others.max() < 1e-5


def test_bones_jitter_and_surfaces(motion):
    skeleton, _, truth = motion
    assert bone_length_spread_mm(truth, skeleton.parents).max() < 1e-9  # rigid bones
    line = np.zeros((5, 1, 3))
    line[:, 0, 0] = 0.5 * np.arange(5) ** 2 / 100.0  # x = a t² / 2 with a = 1 m/s², 10 fps
    assert jitter(line, fps=10.0) == pytest.approx(1.0)
    points = np.random.default_rng(1).normal(size=(200, 3))
    assert surface_distance_mm(points, points + (0.0, 0.0, 0.002)) == pytest.approx(2.0, abs=0.3)
    with pytest.raises(InputError, match="must both be"):
        motion_errors(truth[:, :3], truth, skeleton.joint_names)
