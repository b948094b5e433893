"""The self-intersection check: geometry by hand, and brute-force segment distances."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.errors import InputError
from pfmocap.tracking.collisions import PENALTY, SelfIntersection, segment_distance


@pytest.fixture(scope="module")
def check():
    model = load_body_model("pca")
    return SelfIntersection(model.skeleton_for(model.default_shape()))


def test_segment_distance_against_dense_sampling():
    rng = np.random.default_rng(0)
    p0, p1, q0, q1 = (rng.normal(0, 1, (200, 3)) for _ in range(4))
    p1[:20] = p0[:20] + 1e-9  # a degenerate segment
    q1[20:40] = q0[20:40] + 2.0 * (p1[20:40] - p0[20:40])  # parallel ones
    s = np.linspace(0, 1, 401)
    a = p0[:, None] + s[None, :, None] * (p1 - p0)[:, None]  # (N, S, 3)
    b = q0[:, None] + s[None, :, None] * (q1 - q0)[:, None]
    dense = np.linalg.norm(a[:, :, None] - b[:, None], axis=-1).min(axis=(1, 2))
    exact = segment_distance(p0, p1, q0, q1)
    assert np.all(exact <= dense + 1e-12)
    np.testing.assert_allclose(exact, dense, atol=0.02)
    crossing = segment_distance(np.array([[-1.0, 0, 0]]), np.array([[1.0, 0, 0]]),
                                np.array([[0, -1.0, 0.3]]), np.array([[0, 1.0, 0.3]]))
    np.testing.assert_allclose(crossing, [0.3])


def test_rest_and_natural_poses_are_free_and_a_hand_in_the_chest_collides(check):
    skeleton = check.skeleton
    rest = skeleton.rest_state()[None]
    assert not check.collides(rest)[0]
    joints = skeleton.joint_positions(rest)
    names = skeleton.joint_names
    pelvis, neck = joints[0, names.index("pelvis")], joints[0, names.index("neck")]
    chest = 0.5 * (pelvis + neck)
    moved = np.repeat(joints, 4, axis=0)
    moved[1, names.index("r_wrist")] = chest  # a hand through the chest
    moved[2, names.index("l_wrist")] = chest + [0.0, -0.6, 0.0]  # well in front of it
    moved[2, names.index("l_elbow")] = chest + [0.0, -0.3, 0.0]
    moved[3, names.index("l_knee")] = moved[3, names.index("r_knee")]  # knees through each other
    assert check.collides_joints(moved).tolist() == [False, True, False, True]
    np.testing.assert_array_equal(check.penalty(rest), [0.0])
    assert PENALTY > 0


def test_the_check_needs_the_limbs():
    from pfmocap.body.skeleton import Joint, Skeleton

    inf = float("inf")
    root = Joint("pelvis", -1, (0.0, 0.0, 1.0), "free", names=tuple("xyzabc"),
                 lower=(-inf,) * 6, upper=(inf,) * 6)
    torso_only = Skeleton([root, Joint("neck", 0, (0.0, 0.0, 0.5), "fixed")])
    with pytest.raises(InputError, match="self-intersection check needs the joints l_ankle"):
        SelfIntersection(torso_only)
