"""2D keypoints of a session: the stored file, and the detector on rendered frames against
the projected true joints."""

import shutil

import numpy as np
import pytest

from pfmocap import cli
from pfmocap.errors import InputError
from pfmocap.io.session import load_session
from pfmocap.vision.keypoints import (
    FILE_NAME,
    JOINT_LANDMARKS,
    N_LANDMARKS,
    SessionKeypoints,
    as_keypoints,
    detect_keypoints,
    empty_points,
    read_keypoints,
)
from pfmocap.vision.observation import observe


@pytest.fixture
def own_session(synthetic_session, tmp_path):
    """A copy of a small synthetic session (the cached one is shared by other tests)."""
    shared = synthetic_session(frames=slice(0, 24), fps=30, noise="realistic", seed=2)
    shutil.copytree(shared.path, tmp_path / "session", symlinks=True)
    return load_session(tmp_path / "session")


def test_the_file_round_trips_and_follows_the_sessions_cameras(tmp_path):
    points = empty_points(3, 2)
    points[1, 0, :, :2] = np.arange(2 * N_LANDMARKS).reshape(N_LANDMARKS, 2)
    points[1, 0, :, 2] = 0.9
    path = SessionKeypoints(points, [4, 5, 6], ["a", "b"]).write(tmp_path / FILE_NAME)
    again = read_keypoints(path, ["a", "b"])
    np.testing.assert_array_equal(again.at(5), points[1])
    assert again.at(7) is None and np.isnan(again.at(4)[..., 0]).all()
    swapped = read_keypoints(path, ["b", "a"])  # the session's order
    np.testing.assert_array_equal(swapped.at(5)[1], points[1, 0])
    with pytest.raises(InputError, match="no keypoints of cameras \\['c'\\]"):
        read_keypoints(path, ["a", "c"])
    with pytest.raises(InputError, match="frames, 2 cameras"):
        SessionKeypoints(np.zeros((3, 2, 5, 3)), [0, 1, 2], ["a", "b"])
    with pytest.raises(InputError, match="no such keypoints file"):
        read_keypoints(tmp_path / "none.npz")
    assert not list(tmp_path.glob("*.partial*"))
    landmarks = np.arange(39 * 4, dtype=float).reshape(39, 4)
    stored = as_keypoints(landmarks)
    np.testing.assert_array_equal(stored[:, :2], landmarks[:N_LANDMARKS, :2])
    np.testing.assert_array_equal(stored[:, 2], landmarks[:N_LANDMARKS, 3])
    assert np.isnan(as_keypoints(None)[:, 0]).all() and not as_keypoints(None)[:, 2].any()


def test_detected_keypoints_lie_on_the_rendered_joints(own_session):
    session = own_session
    found = detect_keypoints(session, range(0, 6, 2), progress=False)
    assert found.points.shape == (3, 4, N_LANDMARKS, 3)
    truth = session.truth
    names = [str(n) for n in truth["joint_names"]]
    errors = []
    for row, t in enumerate(found.frames):
        for c, camera in enumerate(session.cameras):
            projected = camera.project(truth["positions"][t])
            for joint, landmark in JOINT_LANDMARKS.items():
                errors.append(np.linalg.norm(found.points[row, c, landmark, :2]
                                             - projected[names.index(joint)]))
    # measured: median 7.5 px, 90th percentile 17 px (656 × 490 cameras)
    assert np.median(errors) < 15 and np.percentile(errors, 90) < 40


def test_the_command_writes_them_and_observations_carry_them(own_session, capsys):
    session = own_session
    assert observe(session, 0).keypoints is None
    assert cli.main(["keypoints", str(session.path), "--frames", "0:2", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "2 frames × 4 cameras" in printed and "of the joints' keypoints visible" in printed
    again = load_session(session.path)
    assert observe(again, 1).keypoints.shape == (4, N_LANDMARKS, 3)
    assert observe(again, 1, keypoints=False).keypoints is None
    assert observe(again, 3).keypoints is None  # a frame not detected
    assert cli.main(["keypoints", str(session.path), "--quiet"]) == 1
    assert "already exists" in capsys.readouterr().err


def _standing_keypoints(cameras):
    """Exact keypoints (C, 33, 3) of the standard skeleton at rest, 1 m up, in ``cameras``."""
    from pfmocap.body.skeletons import standard
    from tests.vision.exact_keypoints import exact_keypoints

    skeleton = standard()
    state = np.zeros(skeleton.layout.size)
    joints = skeleton.joint_positions(state[None]) + np.array([0.0, 0.0, 0.1])
    return exact_keypoints(cameras, joints, skeleton.joint_names)[0]


def test_detections_that_disagree_with_the_other_cameras_are_unseen():
    from pfmocap.geometry.rigs import ring_rig
    from pfmocap.vision.keypoints import agreeing_keypoints

    cameras = ring_rig(4)
    exact = _standing_keypoints(cameras)
    np.testing.assert_array_equal(agreeing_keypoints(exact, cameras), exact)
    wrong = exact.copy()
    wrong[2, :, :2] += np.array([180.0, 40.0])  # camera 3 found something else
    judged = agreeing_keypoints(wrong, cameras)
    assert not judged[2, :, 2].any()  # every landmark of camera 3, the feet's too
    np.testing.assert_array_equal(judged[[0, 1, 3]], wrong[[0, 1, 3]])
    np.testing.assert_array_equal(judged[..., :2], wrong[..., :2])  # positions kept
    assert wrong[2, JOINT_LANDMARKS["l_knee"], 2] == 1.0  # the input is not changed
    wrist = exact.copy()
    wrist[1, JOINT_LANDMARKS["l_wrist"], :2] += 60.0  # camera 2 misplaced one wrist
    judged = agreeing_keypoints(wrist, cameras)
    assert judged[1, JOINT_LANDMARKS["l_wrist"], 2] == 0.0
    others = [k for k in range(N_LANDMARKS) if k != JOINT_LANDMARKS["l_wrist"]]
    np.testing.assert_array_equal(judged[1, others], wrist[1, others])
    np.testing.assert_array_equal(judged[[0, 2, 3]], wrist[[0, 2, 3]])
    both = wrong.copy()  # then the wrist has two views that agree: nothing to judge by
    both[1, JOINT_LANDMARKS["l_wrist"], :2] += 60.0
    assert agreeing_keypoints(both, cameras)[1, JOINT_LANDMARKS["l_wrist"], 2] == 1.0
    # a 10-cm error at ~3.8 m is ~17 px with this rig: 8 px off is kept
    near = exact.copy()
    near[0, list(JOINT_LANDMARKS.values()), :2] += 8.0
    np.testing.assert_array_equal(agreeing_keypoints(near, cameras), near)
    two = ring_rig(2)  # two views cannot tell which is wrong
    shifted = _standing_keypoints(two)
    shifted[0, :, :2] += 180.0
    np.testing.assert_array_equal(agreeing_keypoints(shifted, two), shifted)
    assert agreeing_keypoints(None, cameras) is None


def test_a_lone_confident_detection_is_judged_by_the_other_cameras_guesses():
    """A wrist seen (visibility ≥ 0.5) by one camera only: where the other three cameras'
    low-visibility guesses agree on a point, a detection 0.25 m or more from it is unseen;
    one near it is kept, and guesses that disagree judge nothing."""
    from pfmocap.geometry.rigs import ring_rig
    from pfmocap.vision.keypoints import LONE_DISAGREEMENT, SEEN, agreeing_keypoints

    cameras = ring_rig(4)
    wrist = JOINT_LANDMARKS["l_wrist"]
    lone = _standing_keypoints(cameras)
    lone[[1, 2, 3], wrist, 2] = 0.1  # guessed there, not seen
    np.testing.assert_array_equal(agreeing_keypoints(lone, cameras), lone)
    # 60 px at ~3.8 m with this rig (~17 px a decimetre) is ~0.35 m
    astray = lone.copy()
    astray[0, wrist, 1] -= 60.0
    judged = agreeing_keypoints(astray, cameras)
    assert judged[0, wrist, 2] == 0.0
    assert (judged[[1, 2, 3], wrist, 2] == SEEN).all()  # then nobody sees it: the guesses
    judged[:, wrist, 2] = astray[:, wrist, 2]
    np.testing.assert_array_equal(judged, astray)  # nothing else changed
    assert LONE_DISAGREEMENT > 0.1
    near = lone.copy()
    near[0, wrist, 1] -= 25.0  # ~0.15 m: within LONE_DISAGREEMENT
    np.testing.assert_array_equal(agreeing_keypoints(near, cameras), near)
    scattered = astray.copy()  # the guesses disagree among themselves: nothing to judge by
    scattered[1, wrist, :2] += 90.0
    scattered[2, wrist, :2] -= 90.0
    np.testing.assert_array_equal(agreeing_keypoints(scattered, cameras), scattered)
    missing = astray.copy()  # guesses in only two other cameras (the third found nobody)
    missing[3, wrist, :2] = np.nan
    np.testing.assert_array_equal(agreeing_keypoints(missing, cameras), missing)


def test_where_no_camera_sees_a_joint_three_agreeing_guesses_stand_in():
    """A wrist no camera sees (visibility < 0.5 everywhere): the guesses of three or more
    cameras that agree count as seen, at visibility SEEN; the one astray among four is
    left as it was, and scattered guesses, guesses in two cameras only, or a joint one
    camera sees change nothing."""
    from pfmocap.geometry.rigs import ring_rig
    from pfmocap.vision.keypoints import SEEN, agreeing_keypoints

    cameras = ring_rig(4)
    wrist = JOINT_LANDMARKS["l_wrist"]
    hidden = _standing_keypoints(cameras)
    hidden[:, wrist, 2] = [0.1, 0.02, 0.3, 0.2]
    judged = agreeing_keypoints(hidden, cameras)
    np.testing.assert_array_equal(judged[:, wrist, 2], SEEN)
    judged[:, wrist, 2] = hidden[:, wrist, 2]
    np.testing.assert_array_equal(judged, hidden)  # nothing else changed
    one_astray = hidden.copy()
    one_astray[3, wrist, :2] += 90.0  # ~0.5 m off
    judged = agreeing_keypoints(one_astray, cameras)
    np.testing.assert_array_equal(judged[:, wrist, 2], np.float32([SEEN, SEEN, SEEN, 0.2]))
    scattered = one_astray.copy()
    scattered[1, wrist, :2] -= 90.0
    np.testing.assert_array_equal(agreeing_keypoints(scattered, cameras), scattered)
    two = hidden.copy()
    two[[0, 1], wrist, :2] = np.nan  # found nobody there
    np.testing.assert_array_equal(agreeing_keypoints(two, cameras), two)
    one_sees = hidden.copy()
    one_sees[0, wrist, 2] = 0.9  # where it agrees with the guesses, kept, as they are
    np.testing.assert_array_equal(agreeing_keypoints(one_sees, cameras), one_sees)
