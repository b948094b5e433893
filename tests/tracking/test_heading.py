"""Front and back: turning round, the reflected pose silhouettes confuse with the truth,
and the tracker turning a start that faces the wrong way back."""

from pathlib import Path

import numpy as np
import pytest

import pfmocap
from pfmocap.body import load_body_model
from pfmocap.body.retarget import retarget_clip
from pfmocap.body.skeletons import standard
from pfmocap.errors import InputError
from pfmocap.evaluate import motion_errors
from pfmocap.io.bvh import read_bvh
from pfmocap.tracking.heading import (
    coronal_reflection,
    facing_alike,
    front_to_back,
    heading_dof,
    mirror_names,
    turned_round,
)


@pytest.mark.parametrize("parameterisation", ["expmap", "euler"])
def test_turned_round_faces_the_other_way(parameterisation):
    skeleton = standard(parameterisation)
    state = skeleton.rest_state()
    heading = heading_dof(skeleton)
    for turn in (0.0, 0.6, 2.0):
        a = state.copy()
        a[heading] = turn
        b = turned_round(skeleton, a, heading)
        assert facing_alike(skeleton, a, a) and not facing_alike(skeleton, a, b)
        joints = skeleton.joint_positions(np.stack([a, b]))
        # half a turn about the vertical through the root: heights kept, plan reversed
        np.testing.assert_allclose(joints[1, :, 2], joints[0, :, 2], atol=1e-9)
        np.testing.assert_allclose(joints[1, :, :2] - joints[1, 0, :2],
                                   -(joints[0, :, :2] - joints[0, 0, :2]), atol=1e-9)


def test_the_other_side_of_each_joint():
    names = ["pelvis", "l_hip", "r_hip", "l_knee", "r_knee", "neck"]
    assert list(mirror_names(names)) == [0, 2, 1, 4, 3, 5]


def test_the_coronal_reflection_worked_out_by_hand():
    names = ["pelvis", "l_hip", "r_hip", "l_hand", "r_hand"]
    # a body facing −y (left along +x), its left hand reaching 0.4 m forward
    joints = np.array([[1.0, 2.0, 1.0], [1.1, 2.0, 1.0], [0.9, 2.0, 1.0],
                       [1.3, 1.6, 1.2], [0.7, 2.0, 0.8]])
    reflected = coronal_reflection(joints, names)
    # turned round, the new left hand is where the right hand was, mirrored front to back
    # (it was in the plane: unchanged), and the new right hand reaches 0.4 m behind
    np.testing.assert_allclose(reflected, [[1.0, 2.0, 1.0], [0.9, 2.0, 1.0],
                                           [1.1, 2.0, 1.0], [0.7, 2.0, 0.8],
                                           [1.3, 2.4, 1.2]], atol=1e-12)
    np.testing.assert_allclose(coronal_reflection(reflected, names), joints, atol=1e-12)


@pytest.fixture(scope="module")
def walking():
    """The pca body's skeleton and four poses of the shipped CMU walk (131_01)."""
    skeleton = load_body_model("pca").skeleton
    clip = read_bvh(Path(pfmocap.__file__).parent / "data" / "131_01.bvh")
    fitted = retarget_clip(clip, skeleton, frames=slice(1, 121, 30))
    return fitted.skeleton, fitted.states


def test_front_to_back_puts_each_joint_where_the_other_side_was_reflected(walking):
    skeleton, states = walking
    for state in states:
        turned = front_to_back(skeleton, state)
        joints = skeleton.joint_positions(np.stack([state, turned]))
        target = coronal_reflection(joints[0], skeleton.joint_names)
        assert np.linalg.norm(joints[1] - target, axis=1).max() < 0.02
        assert not facing_alike(skeleton, state, turned)
        # twice: the pose itself again
        back = skeleton.joint_positions(front_to_back(skeleton, turned)[None])[0]
        assert np.linalg.norm(back - joints[0], axis=1).max() < 0.02


def _with_true_keypoints(session, folder):
    """A copy of ``session`` whose keypoints.npz holds the true joints' projections."""
    import shutil

    from pfmocap.io.session import load_session
    from pfmocap.vision.keypoints import SessionKeypoints
    from tests.vision.exact_keypoints import exact_keypoints

    copy = load_session(shutil.copytree(session.path, folder))
    positions, names = copy.truth["positions"], [str(n) for n in copy.truth["joint_names"]]
    points = exact_keypoints(copy.cameras, positions, names)
    SessionKeypoints(points, np.arange(len(positions)), copy.cameras.names).write(
        copy.path / "keypoints.npz")
    return copy


def test_a_start_turned_front_to_back_is_turned_back(synthetic_session, tmp_path):
    """The tracker's heading check, with keypoints that are the truth's projections."""
    from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood

    session = synthetic_session(frames=slice(0, 40), fps=30, noise="clean", seed=1,
                                shape_seed=5)
    model = load_body_model("pca")
    session = _with_true_keypoints(session, tmp_path / "session")
    truth = session.truth
    skeleton = model.skeleton_for(truth["shape"])
    wrong = front_to_back(skeleton, truth["states"][0])
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras)
    frames = range(0, 8)
    late = {}
    for check in (4, 0):
        tracker = Tracker(model, truth["shape"], likelihood,
                          TrackerSettings(n_particles=100, n_layers=2, refine_evaluations=300,
                                          heading_check=check, seed=1))
        result = tracker.track(session, wrong, frames=frames, progress=False)
        late[check] = motion_errors(result.joints[-4:], truth["positions"][4:8],
                                    model.skeleton.joint_names)["mpjpe_mm"]
        assert facing_alike(skeleton, result.states[-1], truth["states"][7]) == (check > 0)
        if check:
            assert result.recoveries[0] == 0
    assert late[4] < 60.0 and late[0] > 100.0, late  # 32 and 149 mm
    with pytest.raises(InputError, match="heading_check"):
        Tracker(model, truth["shape"], likelihood, TrackerSettings(heading_check=-1))
