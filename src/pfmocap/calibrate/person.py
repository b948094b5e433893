"""Cameras' poses refined from the person they watch: a bundle adjustment on 2D keypoints.

A calibration that is a degree or a few centimetres off (a Qualisys or board calibration
made on another day, a camera knocked) puts the body's silhouette beside its mask in that
camera and biases everything tracked. The person is a calibration object of their own:
each keypoint seen by three or more cameras that agree is a 3D point, and the cameras'
poses and those points are adjusted together to bring every point onto its keypoints
(scipy's least_squares, a sparse Jacobian, a Cauchy loss, as a board's bundle adjustment
in :mod:`pfmocap.calibrate.extrinsics`). Intrinsics stay as they are.

A detector's keypoints fix the rig only up to a similarity (where the world is, how it
is turned, how big): a prior pulls each camera towards its starting pose (σ 2° and
100 mm), so the world keeps the calibration's floor, axes and scale and only what the
keypoints contradict moves. Views a point's other views disagree with (a left–right swap
in one camera) are dropped before, and again after, the adjustment.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix
from scipy.spatial.transform import Rotation

from pfmocap.errors import CalibrationError, InputError
from pfmocap.geometry.camera import Camera, distortion
from pfmocap.geometry.triangulation import triangulate_many

#: the prior's spread of each camera's rotation (rad) and centre (m) about its start
ROTATION_SIGMA = np.radians(2.0)
CENTRE_SIGMA = 0.1
#: the robust (Cauchy) loss's scale, in medians of the keypoints' residuals at the start
#: of each adjustment (about twice their σ), and its least (px)
LOSS_SCALE = 1.7
MIN_LOSS_SCALE = 1.0
#: a view farther than this (m, at the point's depth) from the point of the others is dropped
MAX_VIEW_ERROR = 0.1
#: after an adjustment, a keypoint this many times the median residual off is left out
OUTLIER_FACTOR = 4.0
#: fewer points than this seen by a camera cannot move it
MIN_POINTS = 30
#: fewer points in all than this, and the summary says the rig rests on few (on the demo,
#: 4 frames' 64 points turned the cameras 1.2–2.3°, 100 frames' 1,540 points 0.6–1.6°)
STEADY_POINTS = 400


@dataclass
class PersonCalibration:
    """The refined ``cameras``; per camera, each keypoint's distance from the point its
    other cameras triangulate (median px, :func:`cross_view_errors`) ``before`` and
    ``after``, the change of its rotation (degrees) and centre (mm), and the keypoints it
    contributed; the number of 3D points adjusted."""

    cameras: list[Camera]
    before: dict[str, float]
    after: dict[str, float]
    rotated_deg: dict[str, float]
    moved_mm: dict[str, float]
    n_keypoints: dict[str, int]
    n_points: int

    def summary(self) -> str:
        lines = [f"bundle adjustment of {len(self.cameras)} cameras on {self.n_points} "
                 "keypoint points; each camera's keypoints against the points its others "
                 "triangulate (median px):"]
        for camera in self.cameras:
            name = camera.name
            lines.append(f"  {name}: {self.before[name]:.1f} → {self.after[name]:.1f} px, "
                         f"turned {self.rotated_deg[name]:.2f}°, moved "
                         f"{self.moved_mm[name]:.0f} mm ({self.n_keypoints[name]} keypoints)")
        if self.n_points < STEADY_POINTS:
            lines.append(f"  only {self.n_points} points: with more frames (≥ "
                         f"{STEADY_POINTS}) the cameras would move less on the detector's "
                         "noise")
        return "\n".join(lines)


def cross_view_errors(cameras: Sequence[Camera], pixels: np.ndarray,
                      min_views: int = 2, max_error: float = MAX_VIEW_ERROR) -> np.ndarray:
    """Per camera, the median distance (px) of its keypoints from the points triangulated
    by the other cameras alone: how well the camera agrees with the rest of the rig.
    ``pixels`` (N, C, 2), NaN where unseen; NaN for a camera with nothing to compare."""
    medians = np.full(len(cameras), np.nan)
    for c, camera in enumerate(cameras):
        others = [o for o in range(len(cameras)) if o != c]
        points, _ = triangulate_many([cameras[o] for o in others], pixels[:, others],
                                     min_views=min_views, max_error=max_error)
        seen = np.isfinite(points[:, 0]) & np.all(np.isfinite(pixels[:, c]), axis=1)
        if seen.any():
            errors = np.linalg.norm(camera.project(points[seen]) - pixels[seen, c], axis=1)
            medians[c] = float(np.nanmedian(errors))
    return medians


class _Adjustment:
    """Parameters (each camera's rotation vector and translation, then each point), the
    residuals (keypoints in px, then the prior in units of the loss's scale) and the
    Jacobian's sparsity."""

    def __init__(self, cameras: Sequence[Camera], pixels: np.ndarray,
                 kept: np.ndarray, loss_scale: float) -> None:
        self.start, self.loss_scale = list(cameras), loss_scale
        self.C = len(cameras)
        self.point, self.cam = np.nonzero(kept)
        self.uv = pixels[self.point, self.cam]
        self.n_points = pixels.shape[0]
        self.K = np.array([c.K for c in cameras])
        self.dist = np.array([c.distortion for c in cameras])
        self.rotation0 = Rotation.from_matrix(np.array([c.R for c in cameras]))
        self.centre0 = np.array([c.centre for c in cameras])

    def pack(self, cameras: Sequence[Camera], points: np.ndarray) -> np.ndarray:
        poses = [np.r_[Rotation.from_matrix(c.R).as_rotvec(), c.t] for c in cameras]
        return np.concatenate([np.concatenate(poses), points.ravel()])

    def unpack(self, x: np.ndarray) -> tuple[Rotation, np.ndarray, np.ndarray]:
        poses = x[:6 * self.C].reshape(self.C, 6)
        return (Rotation.from_rotvec(poses[:, :3]), poses[:, 3:],
                x[6 * self.C:].reshape(self.n_points, 3))

    def residuals(self, x: np.ndarray) -> np.ndarray:
        rotation, t, points = self.unpack(x)
        R = rotation.as_matrix()
        local = np.einsum("nij,nj->ni", R[self.cam], points[self.point]) + t[self.cam]
        z = np.where(local[:, 2] > 1e-6, local[:, 2], 1e-6)
        xd, yd = distortion(local[:, 0] / z, local[:, 1] / z, *self.dist[self.cam].T)
        K = self.K[self.cam]
        u = K[:, 0, 0] * xd + K[:, 0, 1] * yd + K[:, 0, 2]
        v = K[:, 1, 1] * yd + K[:, 1, 2]
        keypoints = (np.stack([u, v], axis=1) - self.uv).ravel()
        turned = (rotation * self.rotation0.inv()).as_rotvec() / ROTATION_SIGMA
        centres = -np.einsum("nji,nj->ni", R, t)
        moved = (centres - self.centre0) / CENTRE_SIGMA
        return np.concatenate([keypoints, self.loss_scale * np.concatenate([turned, moved],
                                                                      axis=1).ravel()])

    def sparsity(self) -> coo_matrix:
        n = len(self.cam)
        rows, cols = [], []
        for axis in (0, 1):
            for k in range(6):
                rows.append(2 * np.arange(n) + axis)
                cols.append(6 * self.cam + k)
            for k in range(3):
                rows.append(2 * np.arange(n) + axis)
                cols.append(6 * self.C + 3 * self.point + k)
        prior = 2 * n + np.arange(6 * self.C)
        for k in range(6):
            rows.append(prior)
            cols.append(6 * (np.arange(6 * self.C) // 6) + k)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        return coo_matrix((np.ones(rows.size), (rows, cols)),
                          shape=(2 * n + 6 * self.C, 6 * self.C + 3 * self.n_points))

    def cameras_of(self, x: np.ndarray) -> list[Camera]:
        rotation, t, _ = self.unpack(x)
        return [Camera(c.name, c.size, c.K, c.distortion, R, t[i])
                for i, (c, R) in enumerate(zip(self.start, rotation.as_matrix(), strict=True))]


def refine_extrinsics(cameras: Sequence[Camera], pixels: np.ndarray,
                      rounds: int = 3, max_evaluations: int = 200) -> PersonCalibration:
    """The ``cameras``' poses adjusted to the keypoints ``pixels`` (N, C, 2): N points
    (a landmark at an instant), NaN where a camera did not see it. Points seen by fewer
    than three cameras (two in a rig of two) that agree within :data:`MAX_VIEW_ERROR`
    are left out; ``rounds`` adjustments, the views chosen again after each, without the
    keypoints the last one found :data:`OUTLIER_FACTOR` × its median residual off."""
    cameras = list(cameras)
    pixels = np.asarray(pixels, dtype=float)
    if pixels.ndim != 3 or pixels.shape[1:] != (len(cameras), 2):
        raise InputError(f"keypoints must be (points, {len(cameras)} cameras, 2), got "
                         f"{pixels.shape}")
    names = [c.name for c in cameras]
    before = cross_view_errors(cameras, pixels)
    current = cameras
    outliers = np.zeros(pixels.shape[:2], dtype=bool)
    for _ in range(rounds):
        points, kept = triangulate_many(current, np.where(outliers[..., None], np.nan, pixels),
                                        min_views=min(3, len(cameras)),
                                        max_error=MAX_VIEW_ERROR)
        counts = kept.sum(axis=0)
        if np.any(counts < MIN_POINTS):
            few = {n: int(k) for n, k in zip(names, counts, strict=True) if k < MIN_POINTS}
            raise CalibrationError(
                f"too few keypoints agree with the other cameras to refine {sorted(few)} "
                f"({few}; {MIN_POINTS} needed): the person must be seen by three or more "
                "cameras at once, and the calibration roughly right to begin with")
        used = np.isfinite(points[:, 0])
        start = np.linalg.norm(np.stack([c.project(points[used]) for c in current], axis=1)
                               - pixels[used], axis=2)[kept[used]]
        scale = max(LOSS_SCALE * float(np.median(start)), MIN_LOSS_SCALE)
        problem = _Adjustment(current, pixels[used], kept[used], scale)
        solution = least_squares(problem.residuals, problem.pack(current, points[used]),
                                 jac_sparsity=problem.sparsity(), x_scale="jac",
                                 loss="cauchy", f_scale=scale, method="trf",
                                 max_nfev=max_evaluations, ftol=1e-6)
        current = problem.cameras_of(solution.x)
        errors = np.linalg.norm(solution.fun[:2 * len(problem.cam)].reshape(-1, 2), axis=1)
        far = errors > max(OUTLIER_FACTOR * float(np.median(errors)), scale)
        outliers[np.flatnonzero(used)[problem.point[far]], problem.cam[far]] = True
    after = cross_view_errors(current, pixels)
    rotated = {c.name: float(np.degrees(np.linalg.norm(
        Rotation.from_matrix(r.R @ c.R.T).as_rotvec()))) for c, r in zip(cameras, current,
                                                                         strict=True)}
    moved = {c.name: float(1000 * np.linalg.norm(r.centre - c.centre))
             for c, r in zip(cameras, current, strict=True)}
    return PersonCalibration(current, dict(zip(names, before.tolist(), strict=True)),
                             dict(zip(names, after.tolist(), strict=True)), rotated, moved,
                             dict(zip(names, counts.tolist(), strict=True)), int(used.sum()))


def keypoint_pixels(keypoints, landmarks: Sequence[int] | None = None,
                    seen: float = 0.5) -> np.ndarray:
    """A session's keypoints (:class:`pfmocap.vision.keypoints.SessionKeypoints`) as the
    points of :func:`refine_extrinsics`: (frames × landmarks, C, 2), NaN where a camera
    saw the landmark with visibility under ``seen``. ``landmarks``: BlazePose indices
    (default: the joints' and the feet's, whose places the detector knows best)."""
    from pfmocap.vision.keypoints import FOOT_SITES, JOINT_LANDMARKS

    chosen = list(landmarks) if landmarks is not None else (
        sorted(JOINT_LANDMARKS.values()) + [k for _, k in FOOT_SITES.values()])
    points = keypoints.points[:, :, chosen]  # (F, C, L, 3)
    pixels = np.where((points[..., 2] >= seen)[..., None], points[..., :2], np.nan)
    return pixels.transpose(0, 2, 1, 3).reshape(-1, points.shape[1], 2).astype(float)

