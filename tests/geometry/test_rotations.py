"""Every conversion against scipy.spatial.transform.Rotation, and the special cases."""

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pfmocap.errors import InputError
from pfmocap.geometry.rotations import (
    axis_angle_to_matrix,
    euler_to_matrix,
    expmap_to_matrix,
    is_rotation_matrix,
    matrix_to_axis_angle,
    matrix_to_euler,
    matrix_to_expmap,
    matrix_to_quaternion,
    quaternion_to_matrix,
    reparameterise_expmap,
)

TAIT_BRYAN = ["".join(p) for p in itertools.permutations("xyz")]
PROPER = [a + b + a for a in "xyz" for b in "xyz" if a != b]
ORDERS = [o for base in TAIT_BRYAN + PROPER for o in (base, base.upper())]
N = 3000


@pytest.fixture(scope="module")
def rotations():
    return Rotation.random(N, random_state=0)


def _to_scipy_quaternion(q):
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)  # (w,x,y,z) → (x,y,z,w)


def test_all_twelve_orders_in_both_kinds():
    assert len(ORDERS) == 24 and len(set(o.lower() for o in ORDERS)) == 12


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_matrix_matches_scipy(order):
    angles = np.random.default_rng(1).uniform(-np.pi, np.pi, (N, 3))
    np.testing.assert_allclose(euler_to_matrix(angles, order),
                               Rotation.from_euler(order, angles).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_matches_scipy(rotations, order):
    R = rotations.as_matrix()
    ours = matrix_to_euler(R, order)
    np.testing.assert_allclose(ours, rotations.as_euler(order), atol=1e-9)
    np.testing.assert_allclose(euler_to_matrix(ours, order), R, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_gimbal_lock_gives_a_valid_decomposition_with_the_documented_zero(order):
    rng = np.random.default_rng(2)
    lock = np.pi / 2 if order[0].lower() != order[2].lower() else 0.0
    angles = rng.uniform(-np.pi, np.pi, (200, 3))
    angles[:100, 1] = lock
    angles[100:, 1] = -lock if lock else np.pi
    R = euler_to_matrix(angles, order)
    ours = matrix_to_euler(R, order)
    np.testing.assert_allclose(euler_to_matrix(ours, order), R, atol=1e-9)
    zeroed = 2 if order.isupper() else 0
    np.testing.assert_allclose(ours[:, zeroed], 0.0, atol=1e-12)


def test_expmap_round_trip_matches_scipy(rotations):
    v = rotations.as_rotvec()
    np.testing.assert_allclose(expmap_to_matrix(v), rotations.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(matrix_to_expmap(rotations.as_matrix()), v, atol=1e-9)


def test_quaternion_round_trip_matches_scipy(rotations):
    q = matrix_to_quaternion(rotations.as_matrix())
    assert (q[:, 0] >= 0).all()
    theirs = rotations.as_quat(canonical=True)
    np.testing.assert_allclose(_to_scipy_quaternion(q) * np.sign(theirs[:, 3:]), theirs,
                               atol=1e-12)
    np.testing.assert_allclose(quaternion_to_matrix(3.0 * q), rotations.as_matrix(), atol=1e-12)


def test_axis_angle_matches_scipy(rotations):
    axis, angle = matrix_to_axis_angle(rotations.as_matrix())
    np.testing.assert_allclose(np.linalg.norm(axis, axis=-1), 1.0)
    assert ((angle >= 0) & (angle <= np.pi)).all()
    np.testing.assert_allclose(axis * angle[:, None], rotations.as_rotvec(), atol=1e-9)
    np.testing.assert_allclose(axis_angle_to_matrix(5.0 * axis, angle), rotations.as_matrix(),
                               atol=1e-12)


@pytest.mark.parametrize("theta", [0.0, 1e-12, 1e-8, 1e-5, 1e-4, 2e-4, 1e-2])
def test_small_angles_are_accurate_and_finite(theta):
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    v = axis * theta
    R = expmap_to_matrix(v)
    np.testing.assert_allclose(R, Rotation.from_rotvec(v).as_matrix(), atol=1e-15)
    back = matrix_to_expmap(R)
    assert np.isfinite(back).all()
    np.testing.assert_allclose(back, v, atol=1e-15, rtol=1e-9)


@pytest.mark.parametrize("delta", [0.0, 1e-12, 1e-8, 1e-6])
def test_matrix_to_expmap_keeps_the_axis_near_pi(delta):
    rng = np.random.default_rng(3)
    axes = rng.normal(size=(100, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    v = axes * (np.pi - delta)
    back = matrix_to_expmap(expmap_to_matrix(v))
    # ±v are the same rotation at π; the axis must survive up to sign
    same = np.minimum(np.linalg.norm(back - v, axis=1), np.linalg.norm(back + v, axis=1))
    assert same.max() < 1e-7
    np.testing.assert_allclose(expmap_to_matrix(back), expmap_to_matrix(v), atol=1e-12)


def test_reparameterisation_keeps_the_rotation_and_bounds_the_angle():
    rng = np.random.default_rng(4)
    directions = rng.normal(size=(1000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    v = directions * rng.uniform(0.0, 5 * np.pi, (1000, 1))
    w = reparameterise_expmap(v)
    assert (np.linalg.norm(w, axis=1) <= np.pi + 1e-12).all()
    np.testing.assert_allclose(expmap_to_matrix(w), expmap_to_matrix(v), atol=1e-10)
    inside = np.linalg.norm(v, axis=1) <= np.pi
    np.testing.assert_array_equal(w[inside], v[inside])
    # the Grassia formula for one turn: (1 - 2π/|v|) v
    one = directions[0] * 4.0
    np.testing.assert_allclose(reparameterise_expmap(one), (1 - 2 * np.pi / 4.0) * one)


def test_any_leading_shape_and_single_items():
    angles = np.random.default_rng(5).uniform(-1, 1, (4, 5, 3))
    R = euler_to_matrix(angles, "ZXY")
    assert R.shape == (4, 5, 3, 3)
    assert matrix_to_euler(R, "ZXY").shape == (4, 5, 3)
    assert matrix_to_quaternion(R).shape == (4, 5, 4)
    assert matrix_to_expmap(R[0, 0]).shape == (3,)
    assert is_rotation_matrix(R).all() and not is_rotation_matrix(2 * R).any()
    assert not is_rotation_matrix(np.diag([1.0, 1.0, -1.0]))


@pytest.mark.parametrize("call", [
    lambda: euler_to_matrix(np.zeros(3), "xyx y"),
    lambda: euler_to_matrix(np.zeros(3), "xXy"),
    lambda: euler_to_matrix(np.zeros(3), "xxy"),
    lambda: euler_to_matrix(np.zeros(2), "xyz"),
    lambda: expmap_to_matrix(np.zeros((2, 4))),
    lambda: matrix_to_euler(np.eye(4), "xyz"),
    lambda: quaternion_to_matrix(np.zeros(4)),
    lambda: axis_angle_to_matrix(np.zeros(3), 1.0),
])
def test_bad_input_raises_a_clear_error(call):
    with pytest.raises(InputError):
        call()


@pytest.mark.parametrize("order", [o for o in ORDERS if o[0].lower() != o[2].lower()])
@pytest.mark.parametrize("distance", [4.4e-4, 3e-4, 1e-6])
def test_near_but_not_at_gimbal_lock_the_angles_stay_exact(order, distance):
    angles = np.array([0.3, np.pi / 2 - distance, 0.5])
    R = euler_to_matrix(angles, order)
    np.testing.assert_allclose(euler_to_matrix(matrix_to_euler(R, order), order), R, atol=1e-12)
    np.testing.assert_allclose(matrix_to_euler(R, order), Rotation.from_matrix(R).as_euler(order),
                               atol=1e-6)
