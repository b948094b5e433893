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
