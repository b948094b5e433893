"""One camera's intrinsics from views of a board (OpenCV's calibrateCamera), rejecting
the views that reproject far worse than the others."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from pfmocap.calibrate.boards import Board, Detection
from pfmocap.errors import CalibrationError, InputError

#: the lens models a calibration may fit, as calibrateCamera's flags
DISTORTION_MODELS = {
    "none": cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
    "radial": cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,      # k1, k2
    "standard": cv2.CALIB_FIX_K3,                                    # k1, k2, p1, p2
    "full": 0,                                                       # k1, k2, p1, p2, k3
    "rational": cv2.CALIB_RATIONAL_MODEL,                            # and k4, k5, k6
}
MIN_VIEWS = 3
#: fewer views than this leave the principal point loosely held (OpenCV's and calib.io's
#: advice: 10 or more, the board tilted and near the image's corners)
ADVISED_VIEWS = 10


@dataclass
class IntrinsicCalibration:
    """One camera's intrinsics: ``K``, ``distortion``, the reprojection ``rms`` (px) over the
    kept views, each view's RMS by frame, the frames rejected as outliers, and OpenCV's
    standard deviations of fx, fy, cx, cy (px; from the fit's Jacobian, so a lower bound
    where few views leave the parameters correlated)."""

    name: str
    size: tuple[int, int]
    K: np.ndarray
    distortion: np.ndarray
    rms: float
    view_errors: dict[int, float]
    rejected: dict[int, float]
    n_detected: int
    sigma: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))

    @property
    def n_used(self) -> int:
        """How many views the final fit used."""
        return len(self.view_errors)


def _view_errors(object_points, image_points, K, dist, rvecs, tvecs) -> np.ndarray:
    errors = []
    for obj, img, r, t in zip(object_points, image_points, rvecs, tvecs, strict=True):
        projected, _ = cv2.projectPoints(obj, r, t, K, dist)
        errors.append(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - img.reshape(-1, 2)) ** 2,
                                             axis=1))))
    return np.array(errors)


def calibrate_intrinsics(detections: Mapping[int, Detection], board: Board,
                         size: tuple[int, int], name: str = "camera",
                         distortion: str = "standard", max_view_error: float | None = None,
                         outlier_factor: float = 3.0, n_images: int | None = None,
                         K_guess: np.ndarray | None = None) -> IntrinsicCalibration:
    """Intrinsics from a camera's board detections (by frame), refitting without the views
    whose RMS exceeds ``max_view_error`` px (default: ``outlier_factor`` × the median view's,
    and at least 1 px) until none does."""
    if distortion not in DISTORTION_MODELS:
        raise InputError(f"unknown distortion model {distortion!r}; choose one of "
                         f"{', '.join(DISTORTION_MODELS)}")
    usable = {k: d for k, d in detections.items() if len(d) >= max(board.min_corners, 4)}
    seen = f" of {n_images} images" if n_images is not None else ""
    if len(usable) < MIN_VIEWS:
        raise CalibrationError(
            f"camera {name!r}: the board ({board.describe()}) was found in {len(usable)}"
            f"{seen}; intrinsics need at least {MIN_VIEWS} views of it at different angles "
            f"(check the board's corner counts and square size, the lighting and the focus)")
    flags = DISTORTION_MODELS[distortion]
    if K_guess is not None:
        flags |= cv2.CALIB_USE_INTRINSIC_GUESS
    points = board.object_points
    keys = sorted(usable)
    rejected: dict[int, float] = {}
    while True:
        object_points = [points[usable[k].ids].astype(np.float32) for k in keys]
        image_points = [usable[k].corners.astype(np.float32) for k in keys]
        K0 = None if K_guess is None else np.array(K_guess, dtype=float)
        rms, K, dist, rvecs, tvecs, sigma, _, _ = cv2.calibrateCameraExtended(
            object_points, image_points, size, K0, None, flags=flags)
        errors = _view_errors(object_points, image_points, K, dist, rvecs, tvecs)
        limit = (max(outlier_factor * float(np.median(errors)), 1.0)
                 if max_view_error is None else max_view_error)
        worst = int(np.argmax(errors))
        if errors[worst] <= limit or len(keys) <= MIN_VIEWS:
            break
        rejected[keys[worst]] = float(errors[worst])
        keys = keys[:worst] + keys[worst + 1:]
    dist = dist.reshape(-1)
    dist = dist[:8] if distortion == "rational" else dist[:5]
    return IntrinsicCalibration(name, tuple(int(v) for v in size), K, dist, float(rms),
                                dict(zip(keys, errors.tolist(), strict=True)), rejected,
                                len(detections), np.asarray(sigma, dtype=float).reshape(-1)[:4])
