"""calibrate_rig end to end on rendered board images, against the exact cameras."""

import dataclasses
import time

import numpy as np
import pytest

from pfmocap.calibrate import Checkerboard, calibrate_rig
from pfmocap.errors import CalibrationError
from pfmocap.geometry.rigs import named_rig
from pfmocap.synth.board import random_board_poses, write_board_images

DISTORTIONS = [(-0.12, 0.03, 0.001, -0.0005), (-0.10, 0.02, -0.0008, 0.0004),
               (-0.14, 0.04, 0.0, 0.001), (-0.11, 0.025, 0.0005, 0.0)]


@pytest.fixture(scope="module")
def board() -> Checkerboard:
    return Checkerboard(rows=7, cols=10, square=0.1, sector_fallback=False)


@pytest.fixture(scope="module")
def exact_rig():
    """The humaneva4 layout 2.5 m round the origin, each lens with its own distortion."""
    return [dataclasses.replace(c, distortion=np.array(d))
            for c, d in zip(named_rig("humaneva4", radius=2.5), DISTORTIONS, strict=True)]


@pytest.fixture(scope="module")
def board_folders(exact_rig, board, tmp_path_factory):
    poses = random_board_poses(board, 20, np.random.default_rng(1), spread=0.5,
                               heights=(0.6, 1.4))
    return write_board_images(exact_rig, board, poses, tmp_path_factory.mktemp("boards"),
                              supersample=2, noise=1.0)


def test_a_rendered_rig_calibrates_to_the_exact_cameras(board_folders, exact_rig, board):
    start = time.perf_counter()
    result = calibrate_rig(board_folders, None, board, floor_frame=0, refine_intrinsics=True,
                           progress=False)
    elapsed = time.perf_counter() - start
    print(result.summary(), f"\ncalibrated in {elapsed:.1f} s")
    assert result.rig.names == [c.name for c in exact_rig]
    for camera, exact in zip(result.rig, exact_rig, strict=True):
        error = np.linalg.norm(camera.centre - exact.centre)
        angle = np.degrees(np.arccos(np.clip((np.trace(camera.R @ exact.R.T) - 1) / 2, -1, 1)))
        focal = abs(camera.K[0, 0] / exact.K[0, 0] - 1)
        print(f"{camera.name}: centre error {error * 1000:.2f} mm, rotation {angle:.3f}°, "
              f"focal {focal * 100:.2f} %, RMS {result.rms[camera.name]:.3f} px")
        assert result.rms[camera.name] <= 0.5
        assert error <= 0.005
        assert angle <= 0.2
        assert focal <= 0.005
        assert result.intrinsic_detections[camera.name] >= 6


def test_a_folder_without_a_board_names_the_camera_and_the_count(tmp_path, board):
    import cv2

    folder = tmp_path / "camX"
    folder.mkdir()
    for k in range(3):
        cv2.imwrite(str(folder / f"{k}.png"), np.full((120, 160), 128, np.uint8))
    with pytest.raises(CalibrationError, match=r"camera 'camX'.*found in 0 of 3 images"):
        calibrate_rig({"camX": folder}, None, board, progress=False)


def test_cameras_that_never_share_a_view_fail_clearly(board_folders, exact_rig, board,
                                                      tmp_path):
    import cv2

    from pfmocap.calibrate import detect_board

    seen_by_cam1, _, _ = detect_board(board_folders["cam1"], board, progress=False)
    cam3 = tmp_path / "cam3"
    cam3.mkdir()
    for k, image in enumerate(sorted(board_folders["cam3"].iterdir())):
        picture = cv2.imread(str(image))
        cv2.imwrite(str(cam3 / image.name), 0 * picture + 128 if k in seen_by_cam1 else picture)
    with pytest.raises(CalibrationError, match=r"\['cam1', 'cam3'\].*cam1: \d+, cam3: \d+"):
        calibrate_rig({"cam1": exact_rig[0], "cam3": exact_rig[2]},
                      {"cam1": board_folders["cam1"], "cam3": cam3}, board, progress=False)


def test_the_command_line_calibrates_the_rendered_rig(board_folders, exact_rig, tmp_path,
                                                      capsys):
    from pfmocap.cli import main
    from pfmocap.io.calibration import read_calibration

    parent = next(iter(board_folders.values())).parent
    out = tmp_path / "calibration.toml"
    assert main(["calibrate", "--intrinsics", str(parent), "--rows", "7", "--cols", "10",
                 "--square-mm", "100", "--floor-frame", "0", "--refine-intrinsics",
                 "--quiet", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4 cameras" in printed and "RMS" in printed
    rig = read_calibration(out)
    for camera, exact in zip(rig, exact_rig, strict=True):
        assert camera.name == exact.name
        # 6.6 mm at worst here: the command's board also tries the sector-based detector,
        # which finds more views with corners of its own (the API test above: ≤ 5 mm)
        assert np.linalg.norm(camera.centre - exact.centre) <= 0.01
    empty = tmp_path / "nothing"
    (empty / "cam1").mkdir(parents=True)
    assert main(["calibrate", "--intrinsics", str(empty), "--rows", "7", "--cols", "10",
                 "--square-mm", "100", "--quiet", "--out", str(tmp_path / "x.toml")]) == 1
    assert "no image folders or videos" in capsys.readouterr().err


def test_intrinsics_from_a_video(board_folders, exact_rig, board, tmp_path):
    import cv2

    folder = board_folders[exact_rig[0].name]
    video = tmp_path / "cam1.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0,
                             exact_rig[0].size)
    for image in sorted(folder.glob("*.png")):
        writer.write(cv2.imread(str(image)))
    writer.release()
    result = calibrate_rig({"cam1": video}, None, board, extrinsics=False, progress=False)
    camera = result.rig[0]
    assert result.intrinsic_detections["cam1"] >= 6
    assert abs(camera.K[0, 0] / exact_rig[0].K[0, 0] - 1) <= 0.01
    assert np.abs(camera.K[:2, 2] - exact_rig[0].K[:2, 2]).max() <= 3.0
    fit = result.intrinsics["cam1"]
    assert np.all(fit.sigma > 0) and np.all(fit.sigma[2:] < 3.0)
    assert f"± {fit.sigma[2]:.1f}" in result.summary()


def test_a_charuco_rig_calibrates_in_the_frame_of_a_chosen_camera(tmp_path):
    """ChArUco boards rendered through the rig (partial views usable: corners have ids),
    the world put in cam2's frame (``origin_camera``) instead of on a floor board."""
    from pfmocap.calibrate import CharucoBoard

    rig = named_rig("humaneva4", radius=2.5)
    board = CharucoBoard(7, 5, 0.15, 0.11)
    poses = random_board_poses(board, 20, np.random.default_rng(1), spread=0.5,
                               heights=(0.6, 1.4))
    folders = write_board_images(rig, board, poses, tmp_path, supersample=2, noise=1.0)
    result = calibrate_rig(folders, None, board, origin_camera="cam2", refine_intrinsics=True,
                           progress=False)
    print(result.summary())
    origin = rig[1]
    np.testing.assert_allclose(result.rig[1].R, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(result.rig[1].centre, 0.0, atol=1e-9)
    for camera, exact in zip(result.rig, rig, strict=True):
        expected = origin.R @ exact.centre + origin.t  # the exact centre in cam2's frame
        error = np.linalg.norm(camera.centre - expected)
        print(f"{camera.name}: centre {1000 * error:.1f} mm off")
        assert error <= 0.03  # measured 10.5, 0, 11.9, 22.0 mm (7–12 views a camera)
        assert result.rms[camera.name] <= 0.5
