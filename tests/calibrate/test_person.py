"""Cameras' poses refined from a person's keypoints: a rig knocked by a degree and a few
centimetres brought back (up to the similarity the keypoints cannot see), a right rig
left alone, and too few keypoints a clear error."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pfmocap.calibrate.person import cross_view_errors, keypoint_pixels, refine_extrinsics
from pfmocap.errors import CalibrationError
from pfmocap.geometry.camera import Camera
from pfmocap.vision.keypoints import SessionKeypoints


def _rig() -> list[Camera]:
    return [Camera.look_at(f"cam{k + 1:02d}", (3.5 * np.cos(a), 3.5 * np.sin(a), 1.4),
                           (0, 0, 1.0), size=(640, 480), focal=600.0,
                           distortion=(-0.1, 0.02, 0, 0, 0) if k == 1 else None)
            for k, a in enumerate(np.radians([0, 80, 190, 260]))]


def _keypoints(cameras, generator, noise=1.0):
    """A person's worth of points (60 instants × 16 landmarks walking about), seen in every
    camera with ``noise`` px, a tenth unseen and one in twenty a wrong detection."""
    centres = np.c_[np.linspace(-0.6, 0.6, 60), 0.3 * np.sin(np.linspace(0, 3, 60)),
                    np.zeros(60)]
    body = generator.uniform((-0.25, -0.2, 0.05), (0.25, 0.2, 1.7), size=(16, 3))
    points = (centres[:, None] + body[None]).reshape(-1, 3)
    pixels = np.stack([c.project(points) for c in cameras], axis=1)
    pixels += generator.normal(0, noise, pixels.shape)
    pixels[generator.random(pixels.shape[:2]) < 0.1] = np.nan
    wrong = generator.random(pixels.shape[:2]) < 0.05
    pixels[wrong] = generator.uniform((0, 0), (640, 480), (wrong.sum(), 2))
    return pixels


def _knocked(camera: Camera, generator, degrees: float, metres: float) -> Camera:
    axis = generator.normal(size=3)
    turn = Rotation.from_rotvec(np.radians(degrees) * axis / np.linalg.norm(axis)).as_matrix()
    R = turn @ camera.R
    shift = generator.normal(size=3)
    centre = camera.centre + metres * shift / np.linalg.norm(shift)
    return Camera(camera.name, camera.size, camera.K, camera.distortion, R, -R @ centre)


def _aligned_errors(found: list[Camera], truth: list[Camera]) -> tuple[float, float]:
    """The largest rotation (degrees) and centre (mm) error after the similarity that best
    maps the found centres onto the true ones."""
    a = np.array([c.centre for c in found])
    b = np.array([c.centre for c in truth])
    a0, b0 = a - a.mean(0), b - b.mean(0)
    rotation, _ = Rotation.align_vectors(b0, a0)
    scale = np.linalg.norm(b0) / np.linalg.norm(a0)
    mapped = scale * rotation.apply(a0) + b.mean(0)
    centre_mm = 1000 * np.linalg.norm(mapped - b, axis=1).max()
    turn = max(np.degrees(np.linalg.norm(Rotation.from_matrix(
        f.R @ rotation.inv().as_matrix() @ t.R.T).as_rotvec()))
        for f, t in zip(found, truth, strict=True))
    return turn, centre_mm


def test_a_knocked_rig_is_brought_back_to_the_keypoints():
    generator = np.random.default_rng(5)
    truth = _rig()
    pixels = _keypoints(truth, generator)
    knocked = [_knocked(c, generator, 1.5, 0.06) for c in truth]
    assert _aligned_errors(knocked, truth)[0] > 1.0
    refined = refine_extrinsics(knocked, pixels)
    for name in refined.before:  # each camera agrees with the others again, to the noise
        assert refined.before[name] > 2 * refined.after[name], refined.summary()
        assert refined.after[name] < 2.0, refined.summary()
    assert max(refined.before.values()) > 10
    # up to a similarity, the poses are the truth's to what 1 px allows on a body 3.5 m
    # away (a turn of 0.1° and a shift of 6 mm sideways look alike there)
    turn, centre_mm = _aligned_errors(refined.cameras, truth)
    assert turn < 0.3 and centre_mm < 15, (turn, centre_mm)
    # and exact keypoints of another body in the same place agree across the cameras
    exact = _keypoints(truth, np.random.default_rng(8), noise=0.0)
    exact = exact[np.all(np.isfinite(exact), axis=(1, 2))]  # the wrong ones aside
    assert cross_view_errors(knocked, exact).max() > 10
    assert cross_view_errors(refined.cameras, exact).max() < 1.0
    # the prior keeps the world where it was: the rig is not carried off
    assert max(refined.moved_mm.values()) < 150 and max(refined.rotated_deg.values()) < 3
    assert "cam02" in refined.summary() and "only" not in refined.summary()
    few = refine_extrinsics(knocked, pixels[:320])
    assert f"only {few.n_points} points" in few.summary()  # ~300 of 320 kept: few


def test_a_right_rig_stays_where_it_is():
    generator = np.random.default_rng(6)
    truth = _rig()
    refined = refine_extrinsics(truth, _keypoints(truth, generator))
    # moved no more than 1 px of noise allows (see above), and as right as it was
    assert max(refined.rotated_deg.values()) < 0.2
    assert max(refined.moved_mm.values()) < 10
    exact = _keypoints(truth, np.random.default_rng(9), noise=0.0)
    exact = exact[np.all(np.isfinite(exact), axis=(1, 2))]
    assert cross_view_errors(refined.cameras, exact).max() < 1.0


def test_a_camera_that_sees_too_little_is_a_clear_error():
    generator = np.random.default_rng(7)
    truth = _rig()
    pixels = _keypoints(truth, generator)
    pixels[10:, 2] = np.nan
    with pytest.raises(CalibrationError, match=r"cam03.*three or more cameras"):
        refine_extrinsics(truth, pixels)


def test_session_keypoints_become_points_by_instant_and_landmark():
    points = np.full((2, 3, 33, 3), np.nan, dtype=np.float32)
    points[..., 2] = 0.9
    points[1, 2, 13] = (100.0, 200.0, 0.9)  # frame 1, cam 3, the left elbow
    points[1, 0, 13] = (5.0, 6.0, 0.2)  # not seen well enough
    keypoints = SessionKeypoints(points, np.array([4, 5]), ["a", "b", "c"])
    pixels = keypoint_pixels(keypoints, landmarks=[11, 13])
    assert pixels.shape == (4, 3, 2)
    assert np.array_equal(pixels[3, 2], (100, 200)) and np.isnan(pixels[3, 0]).all()


def test_the_command_brings_a_knocked_camera_back_and_keeps_the_old_calibration(
        synthetic_session, tmp_path, capsys):
    import shutil

    from pfmocap import cli
    from pfmocap.geometry.camera import CameraRig
    from pfmocap.io.calibration import read_calibration_toml, write_calibration_toml
    from pfmocap.io.session import load_session
    from pfmocap.vision.keypoints import FOOT_SITES, JOINT_LANDMARKS
    from tests.vision.exact_keypoints import exact_keypoints

    made = synthetic_session(frames=slice(0, 60), fps=10, noise="clean", seed=2)
    folder = shutil.copytree(made.path, tmp_path / "session")
    session = load_session(folder)
    assert cli.main(["calibration", "refine", str(folder)]) != 0  # the CLI's message:
    assert "no keypoints.npz" in capsys.readouterr().err
    truth = list(session.cameras)
    joints = session.truth["positions"]  # (F, J, 3): 16 of them stand for the landmarks
    landmarks = sorted(JOINT_LANDMARKS.values()) + [k for _, k in FOOT_SITES.values()]
    names = [f"joint{j}" for j in range(joints.shape[1])]
    points = exact_keypoints(truth, joints, names, dict(zip(names, landmarks, strict=False)))
    SessionKeypoints(points, np.arange(len(joints)), session.cameras.names).write(
        folder / "keypoints.npz")
    knocked = list(truth)
    knocked[2] = _knocked(truth[2], np.random.default_rng(1), 1.0, 0.05)
    write_calibration_toml(CameraRig(knocked), folder / "calibration.toml")
    assert cli.main(["calibration", "refine", str(folder)]) == 0
    printed = capsys.readouterr().out
    assert "calibration.unrefined.toml" in printed and "cam3" in printed
    kept = read_calibration_toml(folder / "calibration.unrefined.toml")
    assert np.allclose(kept[2].R, knocked[2].R)
    refined = list(read_calibration_toml(folder / "calibration.toml"))
    exact = np.stack([c.project(joints.reshape(-1, 3)) for c in truth], axis=1)
    assert cross_view_errors(knocked, exact).max() > 5
    assert cross_view_errors(refined, exact).max() < 0.5
