"""Calibration formats: round trips, files written as the other tools write them, bodytrack's."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.geometry.rigs import ring_rig
from pfmocap.io.calibration import (
    read_bodytrack_calibration,
    read_calibration,
    read_calibration_toml,
    read_easymocap,
    write_calibration_toml,
)

POSE2SIM_TOML = """\
[cam_01]
name = "cam_01"
size = [ 1920.0, 1080.0,]
matrix = [ [ 1677.2, 0.0, 959.5,], [ 0.0, 1677.9, 539.5,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.046, 0.052, -0.0002, 0.0011,]
rotation = [ 1.665, 0.717, -0.433,]
translation = [ 0.311, 0.821, 3.957,]
fisheye = false

[cam_02]
name = "cam_02"
size = [ 1920.0, 1080.0,]
matrix = [ [ 1690.0, 0.0, 959.5,], [ 0.0, 1690.0, 539.5,], [ 0.0, 0.0, 1.0,],]
distortions = [ 0.0, 0.0, 0.0, 0.0,]
rotation = [ 1.2, -1.1, 1.0,]
translation = [ -0.5, 0.7, 4.2,]
fisheye = false

[metadata]
adjusted = false
error = 0.0
"""


def assert_same_cameras(a: CameraRig, b: CameraRig) -> None:
    assert a.names == b.names
    for x, y in zip(a, b, strict=True):
        assert x.size == y.size
        for field in ("K", "distortion", "R", "t"):
            np.testing.assert_allclose(getattr(x, field), getattr(y, field), atol=1e-9)


def test_toml_round_trip(tmp_path):
    rig = ring_rig(3)
    cameras = [Camera(c.name, c.size, c.K, [0.01, -0.02, 0.001, 0.002, 0.003], c.R, c.t)
               for c in rig]
    path = write_calibration_toml(CameraRig(cameras), tmp_path / "calibration.toml")
    assert_same_cameras(read_calibration(path), CameraRig(cameras))


def test_pose2sim_file_projects_as_opencv(tmp_path):
    path = tmp_path / "Calib.toml"
    path.write_text(POSE2SIM_TOML)
    rig = read_calibration_toml(path)
    assert rig.names == ["cam_01", "cam_02"] and rig[0].size == (1920, 1080)
    points = np.random.default_rng(0).normal(0, 0.5, (50, 3))
    expected, _ = cv2.projectPoints(points, np.array([1.665, 0.717, -0.433]),
                                    np.array([0.311, 0.821, 3.957]),
                                    np.array([[1677.2, 0, 959.5], [0, 1677.9, 539.5], [0, 0, 1]]),
                                    np.array([-0.046, 0.052, -0.0002, 0.0011]))
    np.testing.assert_allclose(rig[0].project(points), expected[:, 0], atol=1e-6)


def test_freemocap_millimetres_are_detected(tmp_path):
    path = tmp_path / "freemocap.toml"
    path.write_text(POSE2SIM_TOML.replace("translation = [ 0.311, 0.821, 3.957,]",
                                          "translation = [ 311.0, 821.0, 3957.0,]")
                    .replace("translation = [ -0.5, 0.7, 4.2,]",
                             "translation = [ -500.0, 700.0, 4200.0,]"))
    np.testing.assert_allclose(read_calibration_toml(path)[0].t, [0.311, 0.821, 3.957])
    np.testing.assert_allclose(read_calibration_toml(path, unit="m")[0].t, [311, 821, 3957])


def write_easymocap(folder: Path, rig: CameraRig) -> None:
    """intri.yml / extri.yml as EasyMocap writes them (OpenCV FileStorage)."""
    intri = cv2.FileStorage(str(folder / "intri.yml"), cv2.FILE_STORAGE_WRITE)
    extri = cv2.FileStorage(str(folder / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    for storage in (intri, extri):
        storage.write("names", [c.name for c in rig])
    for c in rig:
        intri.write(f"K_{c.name}", c.K)
        intri.write(f"dist_{c.name}", c.distortion[:5].reshape(1, 5))
        rvec, _ = cv2.Rodrigues(c.R)
        extri.write(f"R_{c.name}", rvec)
        extri.write(f"Rot_{c.name}", c.R)
        extri.write(f"T_{c.name}", c.t.reshape(3, 1))
    intri.release()
    extri.release()


def test_easymocap_files(tmp_path):
    rig = ring_rig(4, size=(1024, 768))
    cameras = CameraRig([Camera(f"{i + 1:02d}", c.size, c.K, [-0.1, 0.02, 0, 0, 0], c.R, c.t)
                         for i, c in enumerate(rig)])
    write_easymocap(tmp_path, cameras)
    read = read_calibration(tmp_path)
    # EasyMocap stores no image size: twice the principal point, or the size given
    assert read[0].size == (1023, 767)
    assert read_easymocap(tmp_path / "intri.yml", image_size=(1024, 768))[0].size == (1024, 768)
    for x, y in zip(read, cameras, strict=True):
        for field in ("K", "distortion", "R", "t"):
            np.testing.assert_allclose(getattr(x, field), getattr(y, field), atol=1e-9)


def test_bodytrack_cameras_equal_bouguets_model(shared_data):
    folder = shared_data / "bodytrack" / "sequenceB_1" / "CALIB"
    rig = read_bodytrack_calibration(folder)
    assert rig.names == ["CAM1", "CAM2", "CAM3", "CAM4"] and rig[0].size == (640, 480)
    points = np.random.default_rng(1).normal((0, 0, 0), (1.0, 1.0, 0.5), (100, 3)) + (0, 0, 0.9)
    for number, camera in enumerate(rig, 1):
        v = np.loadtxt(folder / f"Camera{number}.cal")
        fc, cc, alpha, kc, R, T = v[0:2], v[2:4], v[4], v[5:10], v[10:19].reshape(3, 3), v[19:22]
        x = points * 1000.0 @ R.T + T  # Bouguet's model written out, millimetres
        xn = x[:, :2] / x[:, 2:]
        r2 = (xn**2).sum(1)
        radial = 1 + kc[0] * r2 + kc[1] * r2**2 + kc[4] * r2**3
        dx = np.stack([2 * kc[2] * xn[:, 0] * xn[:, 1] + kc[3] * (r2 + 2 * xn[:, 0] ** 2),
                       kc[2] * (r2 + 2 * xn[:, 1] ** 2) + 2 * kc[3] * xn[:, 0] * xn[:, 1]], 1)
        xd = radial[:, None] * xn + dx
        expected = np.stack([fc[0] * (xd[:, 0] + alpha * xd[:, 1]) + cc[0],
                             fc[1] * xd[:, 1] + cc[1]], 1)
        np.testing.assert_allclose(camera.project(points), expected, atol=1e-6)


@pytest.mark.parametrize("change, message", [
    (("rotation = [ 1.665, 0.717, -0.433,]\n", ""), "camera 'cam_01': missing rotation"),
    (("matrix = [ [ 1677.2, 0.0, 959.5,], [ 0.0, 1677.9, 539.5,], [ 0.0, 0.0, 1.0,],]",
      "matrix = [ [ 1677.2, 0.0, 959.5,], [ 0.0, 1677.9, 539.5,],]"), "cam_01.*matrix"),
    (("fisheye = false", "fisheye = true"), "fisheye"),
    (("distortions = [ -0.046, 0.052, -0.0002, 0.0011,]", 'distortions = "none"'),
     "cam_01.*distortions must be a list of 4, 5 or 8 numbers"),
    (("distortions = [ -0.046, 0.052, -0.0002, 0.0011,]", 'distortions = [1, 2, "x", 4]'),
     "cam_01.*distortions is not numeric"),
    (("distortions = [ -0.046, 0.052, -0.0002, 0.0011,]", "distortions = [1, 2, nan, 4]"),
     "cam_01.*distortions has values that are not finite"),
    (("size = [ 1920.0, 1080.0,]", 'size = "big"'), "cam_01.*size is not numeric"),
])
def test_bad_toml_files_name_the_file_and_camera(tmp_path, change, message):
    path = tmp_path / "bad.toml"
    path.write_text(POSE2SIM_TOML.replace(*change, 1))
    with pytest.raises(InputError, match=message) as error:
        read_calibration_toml(path)
    assert str(path) in str(error.value)


def test_a_non_rotation_is_refused_with_the_camera_named(tmp_path):
    rig = ring_rig(2)
    write_easymocap(tmp_path, rig)
    writer = cv2.FileStorage(str(tmp_path / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    writer.write("names", rig.names)
    for c in rig:
        writer.write(f"Rot_{c.name}", c.R * (2.0 if c.name == "cam1" else 1.0))
        writer.write(f"T_{c.name}", c.t.reshape(3, 1))
    writer.release()
    with pytest.raises(InputError, match=r"extri.yml: camera 'cam1': R must be a 3×3 rotation"):
        read_easymocap(tmp_path)


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(InputError, match="no such calibration file"):
        read_calibration_toml(tmp_path / "absent.toml")
    with pytest.raises(InputError, match="cannot read the calibration"):
        read_calibration_toml(tmp_path)  # a folder
    (tmp_path / "latin1.toml").write_bytes(b"[cam_0]\nname = \"\xe9\"\n")
    with pytest.raises(InputError, match="not valid TOML"):
        read_calibration_toml(tmp_path / "latin1.toml")
    (tmp_path / "latin1.toml").unlink()
    (tmp_path / "Camera1.cal").write_text("1 2 3")
    with pytest.raises(InputError, match="expected 25 numbers"):
        read_calibration(tmp_path)
    with pytest.raises(InputError, match="not a calibration"):
        read_calibration(tmp_path / "notes.txt")
