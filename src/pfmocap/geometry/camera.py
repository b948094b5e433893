"""Pinhole cameras with OpenCV's lens distortion, and the rig of a session.

A camera maps a world point X (metres) to camera coordinates x = R X + t
(OpenCV axes: x right, y down, z forward), normalises x' = x / z, distorts with
OpenCV's model (radial k1, k2, k3 over k4, k5, k6; tangential p1, p2) and maps to
pixels u = fx x'' + s y'' + cx, v = fy y'' + cy. Pixel centres are at integer
coordinates, as in OpenCV.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.rotations import is_rotation_matrix

#: how many undistortion iterations :meth:`Camera.normalised` runs (as cv2.undistortPoints).
UNDISTORT_ITERATIONS = 20


def distortion(u, v, k1, k2, p1, p2, k3, k4, k5, k6):
    """OpenCV's distortion of normalised coordinates (u, v), arrays or scalars alike:
    (u'', v''). The likelihood kernels inline the same formula (:data:`distort_point`)."""
    r2 = u * u + v * v
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    return (u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u),
            v * radial + p1 * (r2 + 2 * v * v) + 2 * p2 * u * v)


#: :func:`distortion` of one point, compiled to be inlined into numba kernels
distort_point = numba.njit(cache=True, inline="always", error_model="numpy")(distortion)


@numba.njit(cache=True, inline="always", error_model="numpy")
def camera_scalars(K, dist, R, t, scale=1.0):
    """One camera's parameters (K, the 8 distortion coefficients, R, t) and a pyramid
    ``scale`` as a tuple of scalars, for :func:`pixel_of` in the compiled likelihoods
    (loops reading arrays besides their scratch need alias checks, and do not
    vectorise)."""
    return (R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2],
            t[0], t[1], t[2], K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2], dist[0], dist[1],
            dist[2], dist[3], dist[4], dist[5], dist[6], dist[7], scale)


@numba.njit(cache=True, inline="always", error_model="numpy")
def pixel_of(camera, x, y, z):
    """(u, v, depth): the full-resolution pixel of world point (x, y, z) in ``camera``
    (:func:`camera_scalars`), as :meth:`Camera.project`, and its depth; u and v mean
    nothing at depth ≤ 0. Without branches, so that the kernels' loops vectorise. Every
    compiled likelihood projects through it but bodytrack's reference, which keeps its
    own fast-math twin. (numba's cache does not see a change here in its callers' files:
    after one, remove src's ``__pycache__`` folders.)"""
    (r00, r01, r02, r10, r11, r12, r20, r21, r22, t0, t1, t2, fx, skew, cx0, fy, cy0,
     k1, k2, p1, p2, k3, k4, k5, k6, _) = camera
    cx = r00 * x + r01 * y + r02 * z + t0
    cy = r10 * x + r11 * y + r12 * z + t1
    cz = r20 * x + r21 * y + r22 * z + t2
    ud, wd = distort_point(cx / cz, cy / cz, k1, k2, p1, p2, k3, k4, k5, k6)
    return fx * ud + skew * wd + cx0, fy * wd + cy0, cz


@dataclass(frozen=True)
class Camera:
    """One calibrated camera: image ``size`` (width, height) in pixels, intrinsics ``K``,
    ``distortion`` (OpenCV's 4, 5 or 8 coefficients), and the world → camera ``R``, ``t``."""

    name: str
    size: tuple[int, int]
    K: np.ndarray
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        where = f"camera {self.name!r}"
        K = np.asarray(self.K, dtype=float)
        R = np.asarray(self.R, dtype=float)
        t = np.asarray(self.t, dtype=float).reshape(-1)
        dist = np.asarray(self.distortion, dtype=float).reshape(-1)
        for key, value in (("the camera matrix", K), ("R", R), ("t", t)):
            if not np.all(np.isfinite(value)):
                raise InputError(f"{where}: {key} must be finite, got {value.tolist()}")
        if K.shape != (3, 3) or not np.allclose(K[2], (0, 0, 1)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(f"{where}: the camera matrix must be 3×3 [[fx, s, cx], [0, fy, cy], "
                             f"[0, 0, 1]] with positive focal lengths, got {K.tolist()}")
        if R.shape != (3, 3) or not is_rotation_matrix(R, atol=1e-5):
            raise InputError(f"{where}: R must be a 3×3 rotation matrix, got {R.tolist()}")
        if t.shape != (3,):
            raise InputError(f"{where}: t must have 3 values, got {t.tolist()}")
        if dist.size not in (0, 4, 5, 8) or not np.all(np.isfinite(dist)):
            raise InputError(f"{where}: distortion must have 4, 5 or 8 finite coefficients "
                             f"(k1, k2, p1, p2[, k3[, k4, k5, k6]]), got {dist.tolist()}")
        width, height = (int(v) for v in self.size)
        if width <= 0 or height <= 0:
            raise InputError(f"{where}: image size must be positive, got {self.size}")
        full = np.zeros(8)
        full[:dist.size] = dist
        for name, value in (("K", K), ("R", R), ("t", t), ("distortion", full),
                            ("size", (width, height))):
            object.__setattr__(self, name, value)

    @property
    def centre(self) -> np.ndarray:
        """The optical centre in world coordinates, -Rᵀ t."""
        return -self.R.T @ self.t

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.distortion != 0))

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in camera coordinates (..., 3)."""
        return np.asarray(points, dtype=float) @ self.R.T + self.t

    def distort(self, normalised: np.ndarray) -> np.ndarray:
        """OpenCV's distortion of normalised image points (..., 2)."""
        if not self.has_distortion:
            return normalised
        return np.stack(distortion(normalised[..., 0], normalised[..., 1], *self.distortion),
                        axis=-1)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) of world points (..., 3); points at or behind the camera give NaN."""
        x = self.to_camera(points)
        z = x[..., 2:3]
        normalised = x[..., :2] / np.where(z > 1e-9, z, np.nan)
        d = self.distort(normalised)
        K = self.K
        return np.stack([K[0, 0] * d[..., 0] + K[0, 1] * d[..., 1] + K[0, 2],
                         K[1, 1] * d[..., 1] + K[1, 2]], axis=-1)

    def normalised(self, pixels: np.ndarray) -> np.ndarray:
        """Undistorted normalised coordinates (..., 2) of pixels (..., 2) (fixed-point
        iteration, as cv2.undistortPoints)."""
        pixels = np.asarray(pixels, dtype=float)
        K = self.K
        yd = (pixels[..., 1] - K[1, 2]) / K[1, 1]
        xd = (pixels[..., 0] - K[0, 2] - K[0, 1] * yd) / K[0, 0]
        distorted = np.stack([xd, yd], axis=-1)
        if not self.has_distortion:
            return distorted
        k1, k2, p1, p2, k3, k4, k5, k6 = self.distortion
        x, y = xd.copy(), yd.copy()
        for _ in range(UNDISTORT_ITERATIONS):
            r2 = x * x + y * y
            inverse_radial = ((1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
                              / (1 + r2 * (k1 + r2 * (k2 + r2 * k3))))
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            x, y = (xd - dx) * inverse_radial, (yd - dy) * inverse_radial
        return np.stack([x, y], axis=-1)

    def ray(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Back-projection: the camera centre (3,) and unit world directions (..., 3)."""
        n = self.normalised(pixels)
        direction = np.concatenate([n, np.ones(n.shape[:-1] + (1,))], axis=-1) @ self.R
        return self.centre, direction / np.linalg.norm(direction, axis=-1, keepdims=True)

    @classmethod
    def look_at(cls, name: str, position: Sequence[float], target: Sequence[float],
                size: tuple[int, int] = (640, 480), focal: float | None = None,
                up: Sequence[float] = (0.0, 0.0, 1.0),
                distortion: Sequence[float] | None = None) -> Camera:
        """A camera at ``position`` looking at ``target`` with ``up`` up in the image;
        ``focal`` in pixels (default: a 60° horizontal field of view)."""
        position, target, up = (np.asarray(v, dtype=float) for v in (position, target, up))
        forward = target - position
        if np.linalg.norm(forward) < 1e-9:
            raise InputError(f"camera {name!r}: position and target coincide")
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, up)
        if np.linalg.norm(right) < 1e-9:
            raise InputError(f"camera {name!r}: looking along the up direction")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        width, height = size
        f = focal if focal is not None else 0.5 * width / np.tan(np.radians(30.0))
        K = np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
        return cls(name, size, K, np.zeros(5) if distortion is None else distortion,
                   R, -R @ position)


class CameraRig(Sequence[Camera]):
    """The cameras of a session, by index and by name."""

    def __init__(self, cameras: Sequence[Camera]) -> None:
        self.cameras = list(cameras)
        if not self.cameras:
            raise InputError("a camera rig needs at least one camera")
        names = [c.name for c in self.cameras]
        duplicated = sorted({n for n in names if names.count(n) > 1})
        if duplicated:
            raise InputError(f"camera names must be unique, repeated: {duplicated}")
        self._by_name = {c.name: c for c in self.cameras}

    def __len__(self) -> int:
        return len(self.cameras)

    def __getitem__(self, key):  # type: ignore[override]
        if isinstance(key, str):
            if key not in self._by_name:
                raise InputError(f"no camera named {key!r}; the rig has {self.names}")
            return self._by_name[key]
        return self.cameras[key]

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cameras]

    def arrays(self) -> tuple[np.ndarray, ...]:
        """K (C, 3, 3), distortion (C, 8), R (C, 3, 3), t (C, 3) and optical centres (C, 3)
        of every camera, stacked for compiled kernels."""
        return tuple(np.array([getattr(c, name) for c in self.cameras])
                     for name in ("K", "distortion", "R", "t", "centre"))

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (..., C, P, 2) of world points (..., P, 3) in every camera."""
        return np.stack([c.project(points) for c in self.cameras], axis=-3)
