"""Silhouettes: filling projected triangles into a binary mask.

A pixel belongs to a triangle when its centre (integer coordinates, as in OpenCV)
lies inside or on the triangle. :func:`rasterise` is a numba kernel over each
triangle's bounding box; :func:`rasterise_numpy` is the plain reference.
"""

from __future__ import annotations

import numba
import numpy as np

from pfmocap.errors import InputError


@numba.njit(cache=True, inline="always")
def fill_triangle(mask, ax, ay, bx, by, cx, cy, x_min, x_max, y_min, y_max, margin=0) -> None:
    """Set the pixels of one triangle within [x_min, x_max] × [y_min, y_max] to 1 (pixel
    (x, y) at mask[y + margin, x + margin]: a mask with a margin of zeros all round).

    Every pixel centre of the triangle's bounding box is tested with the three edge
    functions, each written as :func:`rasterise_numpy` writes it (so the result is
    exactly its per-pixel rule), without branches: the row loop vectorises. At the
    likelihood's pyramid levels a triangle covers a few pixels, and this costs a third
    less than filling spans between the edges' crossings and testing their ends.
    """
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    if not (area > 0.0 or area < 0.0):  # degenerate, or NaN (behind the camera)
        return
    sign = 1.0 if area > 0.0 else -1.0
    x0 = max(int(np.ceil(min(ax, min(bx, cx)))), x_min)
    x1 = min(int(np.floor(max(ax, max(bx, cx)))), x_max)
    y0 = max(int(np.ceil(min(ay, min(by, cy)))), y_min)
    y1 = min(int(np.floor(max(ay, max(by, cy)))), y_max)
    rise_ab, rise_bc, rise_ca = by - ay, cy - by, ay - cy
    for y in range(y0, y1 + 1):
        # the edge function of p → q at (x, y): (qx − px)(y − py) − (qy − py)(x − px)
        run_ab, run_bc, run_ca = (bx - ax) * (y - ay), (cx - bx) * (y - by), (ax - cx) * (y - cy)
        row = mask[y + margin]
        for x in range(x0, x1 + 1):
            inside = ((sign * (run_ab - rise_ab * (x - ax)) >= 0.0)
                      & (sign * (run_bc - rise_bc * (x - bx)) >= 0.0)
                      & (sign * (run_ca - rise_ca * (x - cx)) >= 0.0))
            row[x + margin] |= np.uint8(inside)


@numba.njit(cache=True)
def _fill_triangles(pixels: np.ndarray, faces: np.ndarray, mask: np.ndarray) -> None:
    height, width = mask.shape
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        fill_triangle(mask, pixels[a, 0], pixels[a, 1], pixels[b, 0], pixels[b, 1],
                      pixels[c, 0], pixels[c, 1], 0, width - 1, 0, height - 1)


def _checked(pixels: np.ndarray, faces: np.ndarray,
             size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    pixels = np.ascontiguousarray(pixels, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if pixels.ndim < 2 or pixels.shape[-1] != 2:
        raise InputError(f"pixels must be (..., V, 2), got shape {pixels.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"faces must be (F, 3), got shape {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= pixels.shape[-2]):
        raise InputError(f"faces index vertices outside 0..{pixels.shape[-2] - 1}")
    if size[0] <= 0 or size[1] <= 0:
        raise InputError(f"image size must be positive, got {size}")
    return pixels, faces


def rasterise(pixels: np.ndarray, faces: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Silhouette masks (..., height, width) of triangles ``faces`` (F, 3) over projected
    vertices ``pixels`` (..., V, 2) in an image of ``size`` (width, height)."""
    pixels, faces = _checked(pixels, faces, size)
    width, height = size
    batch = pixels.shape[:-2]
    flat = pixels.reshape((-1,) + pixels.shape[-2:])
    masks = np.zeros((flat.shape[0], height, width), dtype=np.uint8)
    for i in range(flat.shape[0]):
        _fill_triangles(flat[i], faces, masks[i])
    return masks.reshape(batch + (height, width)).view(bool)


def rasterise_numpy(pixels: np.ndarray, faces: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The plain reference of :func:`rasterise` for one image (every pixel, every triangle)."""
    pixels, faces = _checked(pixels, faces, size)
    width, height = size
    ys, xs = np.mgrid[0:height, 0:width]
    mask = np.zeros((height, width), dtype=bool)
    for a, b, c in pixels[faces]:
        area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        if not np.isfinite(area) or area == 0:
            continue
        sign = np.sign(area)
        inside = np.ones_like(mask)
        for p, q in ((a, b), (b, c), (c, a)):
            inside &= sign * ((q[0] - p[0]) * (ys - p[1]) - (q[1] - p[1]) * (xs - p[0])) >= 0
        mask |= inside
    return mask


def intersection_over_union(a: np.ndarray, b: np.ndarray) -> float:
    """|a ∩ b| / |a ∪ b| of two masks (1 when both are empty)."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union
