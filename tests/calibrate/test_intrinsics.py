"""Intrinsics from the real checkerboard images of Pose2Sim's demo, against its Qualisys
calibration (Calib.qca.txt).

Qualisys writes focal lengths and centre points in sub-pixel units: sensorMaxU / (image
width − 1) = 69568 / 1087 = 64, so pixels are the values / 64. The images are portrait,
1088 × 1920, and U runs along their width (sensorMaxU / 64 = 1087 = width − 1), V along
their height: not swapped. The focal lengths agree to under 1 %; the principal points do
not agree to 2 % (ours sit near (557, 934) in all four cameras, Qualisys's spread over
513–540 and 948–964), so they are held to 5 % of the image size. That is the images' doing,
not this reader's: Pose2Sim's own intrinsics procedure (findChessboardCorners, cornerSubPix
11×11, calibrateCamera with FIX_K3 | USE_LU, pose2sim 0.10.49) run on the same images gives
centres (564.6, 933.0), (555.8, 937.7), (556.1, 928.2), (535.8, 933.0) px: six views of a
4 × 7 board at a time hold the centre loosely, and the summary says so.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from pfmocap.calibrate import Checkerboard, calibrate_rig

from ..conftest import SHARED_DATA

DEMO = SHARED_DATA / "real" / "pose2sim-demo"
SUBPIXELS = 64  # Qualisys's sub-pixel units per pixel (sensorMaxU / fov width)


def qualisys_intrinsics(path: Path) -> dict[str, dict[str, float]]:
    """fx, fy, cx, cy in pixels of each camera of a Qualisys .qca.txt, by serial."""
    cameras = {}
    for camera in ET.parse(path).getroot().iter("camera"):
        intrinsic, fov = camera.find("intrinsic").attrib, camera.find("fov_video").attrib
        scale = float(intrinsic["sensorMaxU"]) / (int(fov["right"]) - int(fov["left"]))
        assert scale == pytest.approx(SUBPIXELS)
        cameras[camera.get("serial")] = {
            "fx": float(intrinsic["focalLengthU"]) / scale,
            "fy": float(intrinsic["focalLengthV"]) / scale,
            "cx": float(intrinsic["centerPointU"]) / scale - int(fov["left"]),
            "cy": float(intrinsic["centerPointV"]) / scale - int(fov["top"]),
        }
    return cameras


@pytest.fixture(scope="module")
def demo() -> Path:
    return DEMO


def test_pose2sim_demo_intrinsics_agree_with_qualisys(demo):
    config = (demo / "Config.toml").read_text()
    assert "intrinsics_corners_nb = [4,7]" in config and "intrinsics_square_size = 60" in config
    board = Checkerboard(rows=7, cols=4, square=0.060)
    folders = {f"cam{k:02d}": demo / "calibration" / "intrinsics" / f"int_cam{k:02d}_img"
               for k in range(1, 5)}
    result = calibrate_rig(folders, None, board, extrinsics=False, progress=False)
    truth = qualisys_intrinsics(demo / "calibration" / "Calib.qca.txt")
    summary = result.summary()
    print(summary)
    assert "caution: cam01, cam02, cam03, cam04 used fewer than 10 board views" in summary
    for camera in result.rig:
        fit, expected = result.intrinsics[camera.name], truth[camera.name]
        assert camera.size == (1088, 1920)
        assert fit.n_used >= 5 and fit.rms < 0.5
        assert np.all((fit.sigma > 0.1) & (fit.sigma < 10.0))  # OpenCV's σ: 1–4 px here
        ours = {"fx": camera.K[0, 0], "fy": camera.K[1, 1], "cx": camera.K[0, 2],
                "cy": camera.K[1, 2]}
        print(camera.name, {k: f"{ours[k]:.1f} vs {expected[k]:.1f} "
                            f"({100 * (ours[k] / expected[k] - 1):+.2f} %)" for k in ours})
        for key in ("fx", "fy"):
            assert ours[key] == pytest.approx(expected[key], rel=0.02)
        assert abs(ours["cx"] - expected["cx"]) <= 0.05 * camera.size[0]
        assert abs(ours["cy"] - expected["cy"]) <= 0.05 * camera.size[1]
