"""Forward kinematics against geometry worked out by hand and a plain scipy reference."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pfmocap.body.skeleton import Joint, Skeleton
from pfmocap.body.skeletons import HUMANEVA_JOINTS, standard
from pfmocap.errors import InputError


@pytest.fixture(scope="module", params=["euler", "expmap"])
def skeleton(request):
    return standard(request.param)


def test_layout_of_the_standard_skeleton(skeleton):
    layout = skeleton.layout
    assert skeleton.n_joints == 21 and layout.size == 43
    assert 30 <= layout.size <= 45
    assert len(set(layout.names)) == layout.size
    assert layout.names[:6] == ["pelvis.tx", "pelvis.ty", "pelvis.tz",
                                "pelvis.rx", "pelvis.ry", "pelvis.rz"]
    assert layout.index("l_knee.flex") == layout.names.index("l_knee.flex")
    assert (layout.lower < layout.upper).all()
    assert set(HUMANEVA_JOINTS) <= set(skeleton.joint_names)
    with pytest.raises(InputError, match="no degree of freedom"):
        layout.index("l_knee.bogus")


def test_rest_pose_is_the_sum_of_offsets(skeleton):
    _, positions = skeleton.forward_kinematics(skeleton.rest_state())
    wrist = positions[skeleton.joint_index("l_wrist")]
    np.testing.assert_allclose(wrist, [0.03 + 0.15 + 0.29 + 0.25, 0.0, 0.98 + 0.10 + 0.22 + 0.13])
    ankle = positions[skeleton.joint_index("r_ankle")]
    np.testing.assert_allclose(ankle, [-0.09, 0.0, 0.98 - 0.05 - 0.86])


def test_knee_and_elbow_flexion_by_hand(skeleton):
    state = skeleton.rest_state()
    state[skeleton.layout.index("l_knee.flex")] = np.pi / 2
    state[skeleton.layout.index("l_elbow.flex")] = np.pi / 2
    state[skeleton.layout.index("r_elbow.flex")] = np.pi / 2
    _, p = skeleton.forward_kinematics(state)
    j = skeleton.joint_index
    np.testing.assert_allclose(p[j("l_ankle")], p[j("l_knee")] + [0.0, 0.43, 0.0], atol=1e-12)
    # the subject faces -y: flexed elbows bring both hands forward
    np.testing.assert_allclose(p[j("l_wrist")], p[j("l_elbow")] + [0.0, -0.25, 0.0], atol=1e-12)
    np.testing.assert_allclose(p[j("r_wrist")], p[j("r_elbow")] + [0.0, -0.25, 0.0], atol=1e-12)


def test_root_translation_and_rotation_move_the_whole_body(skeleton):
    rest = skeleton.joint_positions(skeleton.rest_state(1))[0]
    state = skeleton.rest_state()
    state[:3] = [1.0, -2.0, 0.5]
    state[3:6] = [0.0, 0.0, np.pi / 2]
    moved = skeleton.joint_positions(state[None])[0]
    pelvis = rest[0]
    expected = (rest - pelvis) @ Rotation.from_rotvec([0, 0, np.pi / 2]).as_matrix().T
    np.testing.assert_allclose(moved, expected + pelvis + [1.0, -2.0, 0.5], atol=1e-12)


def reference_kinematics(skeleton, state):
    """Joint by joint with scipy, one pose: R_j = R_parent · R_local, t_j = R_parent o_j + t_p."""
    R_world, t_world = [], []
    for j, joint in enumerate(skeleton.joints):
        q = state[skeleton.layout.slices[j]]
        if joint.kind == "free":
            local = Rotation.from_rotvec(q[3:])
        elif joint.kind == "hinge":
            axis = {"x": [1, 0, 0], "-x": [-1, 0, 0], "z": [0, 0, 1], "-z": [0, 0, -1]}
            local = Rotation.from_rotvec(np.array(axis[joint.axis], float) * q[0])
        elif joint.kind == "saddle":
            local = Rotation.from_euler(joint.order.upper(), q)
        elif joint.kind == "ball" and joint.parameterisation == "expmap":
            local = Rotation.from_rotvec(q)
        elif joint.kind == "ball":
            local = Rotation.from_euler(joint.order.upper(), q)
        else:
            local = Rotation.identity()
        offset = np.array(joint.offset)
        if joint.parent < 0:
            R_world.append(local.as_matrix())
            t_world.append(offset + q[:3])
        else:
            R_world.append(R_world[joint.parent] @ local.as_matrix())
            t_world.append(R_world[joint.parent] @ offset + t_world[joint.parent])
    return np.array(R_world), np.array(t_world)


def test_forward_kinematics_matches_a_plain_reference(skeleton):
    rng = np.random.default_rng(0)
    lower = np.where(np.isfinite(skeleton.layout.lower), skeleton.layout.lower, -2.0)
    upper = np.where(np.isfinite(skeleton.layout.upper), skeleton.layout.upper, 2.0)
    states = rng.uniform(lower, upper, (20, skeleton.layout.size))
    transforms, positions = skeleton.forward_kinematics(states)
    assert transforms.shape == (20, 21, 4, 4) and positions.shape == (20, 21, 3)
    np.testing.assert_allclose(transforms[..., 3, :], np.broadcast_to([0, 0, 0, 1], (20, 21, 4)))
    for k in range(20):
        R, t = reference_kinematics(skeleton, states[k])
        np.testing.assert_allclose(transforms[k, :, :3, :3], R, atol=1e-12)
        np.testing.assert_allclose(positions[k], t, atol=1e-12)


def test_euler_and_expmap_layouts_pose_alike():
    euler, expmap = standard("euler"), standard("expmap")
    rng = np.random.default_rng(1)
    state = np.clip(rng.normal(0.0, 0.4, euler.layout.size), euler.layout.lower,
                    euler.layout.upper)
    converted = state.copy()
    for j, joint in enumerate(euler.joints):
        if joint.kind == "ball":
            block = euler.layout.slices[j]
            converted[block] = Rotation.from_euler(joint.order, state[block]).as_rotvec()
    np.testing.assert_allclose(expmap.joint_positions(converted[None]),
                               euler.joint_positions(state[None]), atol=1e-12)


def test_with_offsets_scales_the_bones(skeleton):
    bigger = skeleton.with_offsets(skeleton.offsets * 1.1)
    state = np.zeros((1, skeleton.layout.size))
    np.testing.assert_allclose(bigger.joint_positions(state), 1.1 * skeleton.joint_positions(state))


def test_new_offsets_pose_as_a_skeleton_built_afresh(skeleton):
    """with_offsets keeps the layout and the compiled tables but for the offsets: its
    kinematics equal a skeleton built from the same joints, before and after the
    original's tables were made."""
    rng = np.random.default_rng(2)
    states = np.clip(rng.normal(0.0, 0.4, (20, skeleton.layout.size)), skeleton.layout.lower,
                     skeleton.layout.upper)
    offsets = skeleton.offsets * rng.uniform(0.8, 1.2, skeleton.offsets.shape)
    before = skeleton.with_offsets(offsets)
    skeleton.forward_kinematics(states)  # the tables made and kept
    after = skeleton.with_offsets(offsets)
    afresh = Skeleton(after.joints)
    for moved in (before, after):
        np.testing.assert_array_equal(moved.forward_kinematics(states)[0],
                                      afresh.forward_kinematics(states)[0])
        np.testing.assert_array_equal(moved.offsets, offsets)
    assert not np.allclose(skeleton.forward_kinematics(states)[1], after.joint_positions(states))


def test_bad_skeletons_and_states_raise():
    with pytest.raises(InputError, match="parents must come first"):
        Skeleton([Joint("root", -1, (0, 0, 0), "free", tuple("abcdef"), (0,) * 6, (1,) * 6),
                  Joint("a", 2, (0, 0, 1), "fixed")])
    with pytest.raises(InputError, match="give 1 DOF names"):
        Skeleton([Joint("root", -1, (0, 0, 0), "free", tuple("abcdef"), (0,) * 6, (1,) * 6),
                  Joint("knee", 0, (0, 0, 1), "hinge")])
    with pytest.raises(InputError, match=r"shape \(N, 43\)"):
        standard().forward_kinematics(np.zeros((3, 42)))


def test_compiled_kernel_agrees_with_the_numpy_reference(skeleton):
    states = np.random.default_rng(3).normal(0.0, 0.5, (500, skeleton.layout.size))
    fast_T, fast_p = skeleton.forward_kinematics(states)
    slow_T, slow_p = skeleton.forward_kinematics_numpy(states)
    np.testing.assert_allclose(fast_T, slow_T, atol=1e-12)
    np.testing.assert_allclose(fast_p, slow_p, atol=1e-12)
    single_T, single_p = skeleton.forward_kinematics(states[7])
    assert single_T.shape == (21, 4, 4)
    np.testing.assert_allclose(single_p, fast_p[7])


@pytest.mark.parametrize("joint, message", [
    (Joint("ball", 0, (0, 0, 1), "ball", ("a", "b", "c"), (0,) * 3, (1,) * 3,
           factors=(("x", 0, 1.0), ("y", 3, 1.0), ("z", 2, 1.0))), "factor index 3"),
    (Joint("ball", 0, (0, 0, 1), "ball", ("a", "b", "c"), (0,) * 3, (1,) * 3, order="XYQ"),
     "Euler axes are x, y or z"),
    (Joint("ball", 0, (0, 0, 1), "ball", ("a", "b", "c"), (0,) * 3, (1,) * 3, order="XXY"),
     "twice in a row"),
    (Joint("knee", 0, (0, 0, 1), "hinge", ("flex",), (0,), (1,), axis=(0.0, 0.0, 0.0)),
     "zero length"),
])
def test_bad_rotation_definitions_are_refused(joint, message):
    root = Joint("root", -1, (0, 0, 0), "free", tuple("abcdef"), (0,) * 6, (1,) * 6)
    with pytest.raises(InputError, match=message):
        Skeleton([root, joint])
