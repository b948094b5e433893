"""Casting rays against triangle meshes (Möller–Trumbore), in a numba kernel."""

from __future__ import annotations

import numba
import numpy as np

from pfmocap.errors import InputError


@numba.njit(cache=True)
def _hits(origins: np.ndarray, directions: np.ndarray, triangles: np.ndarray,
          last: bool, out: np.ndarray) -> None:
    for r in range(origins.shape[0]):
        ox, oy, oz = origins[r, 0], origins[r, 1], origins[r, 2]
        dx, dy, dz = directions[r, 0], directions[r, 1], directions[r, 2]
        best = -np.inf if last else np.inf
        for f in range(triangles.shape[0]):
            tri = triangles[f]
            ax, ay, az = tri[0, 0], tri[0, 1], tri[0, 2]
            e1x, e1y, e1z = tri[1, 0] - ax, tri[1, 1] - ay, tri[1, 2] - az
            e2x, e2y, e2z = tri[2, 0] - ax, tri[2, 1] - ay, tri[2, 2] - az
            px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
            det = e1x * px + e1y * py + e1z * pz
            if abs(det) < 1e-15:
                continue
            inverse = 1.0 / det
            sx, sy, sz = ox - ax, oy - ay, oz - az
            u = (sx * px + sy * py + sz * pz) * inverse
            if u < 0.0 or u > 1.0:
                continue
            qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
            v = (dx * qx + dy * qy + dz * qz) * inverse
            if v < 0.0 or u + v > 1.0:
                continue
            t = (e2x * qx + e2y * qy + e2z * qz) * inverse
            if t > 0.0 and ((t > best) if last else (t < best)):
                best = t
        out[r] = np.inf if best == -np.inf else best


def first_hits(origins: np.ndarray, directions: np.ndarray, vertices: np.ndarray,
               faces: np.ndarray, last: bool = False) -> np.ndarray:
    """Distance (R,) along each ray origin + t·direction to the first triangle it meets
    (t > 0, in units of the direction's length), or to the last one with ``last``; inf
    where it meets none."""
    origins = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    if origins.shape != directions.shape:
        raise InputError(f"{len(origins)} ray origins but {len(directions)} directions")
    triangles = np.ascontiguousarray(np.asarray(vertices, dtype=np.float64)[faces])
    out = np.empty(len(origins))
    _hits(origins, directions, triangles, last, out)
    return out
