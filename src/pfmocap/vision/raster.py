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
def _inside(sign, ax, ay, bx, by, cx, cy, x, y) -> bool:
    """Whether pixel centre (x, y) is inside or on the triangle (edge functions ≥ 0)."""
    return (sign * ((bx - ax) * (y - ay) - (by - ay) * (x - ax)) >= 0.0
            and sign * ((cx - bx) * (y - by) - (cy - by) * (x - bx)) >= 0.0
            and sign * ((ax - cx) * (y - cy) - (ay - cy) * (x - cx)) >= 0.0)


@numba.njit(cache=True, inline="always")
def _edge_bound(sign, px, py, qx, qy):
    slope = -sign * (qy - py)  # the edge function is slope·x + offset(y) on row y
    if slope > 0.0 or slope < 0.0:
        return (sign * (qx - px) / -slope, sign * ((qy - py) * px - (qx - px) * py) / -slope,
                1 if slope > 0.0 else -1)
    return sign * (qx - px), -sign * (qx - px) * py, 0


@numba.njit(cache=True, inline="always")
def _apply_bound(low, high, bound, kind):
    if kind > 0:
        return max(low, bound), high
    if kind < 0:
        return low, min(high, bound)
    if bound < 0.0:
        return 1.0, 0.0
    return low, high


@numba.njit(cache=True, inline="always")
def fill_triangle(mask, ax, ay, bx, by, cx, cy, x_min, x_max, y_min, y_max) -> None:
    """Set the pixels of one triangle within [x_min, x_max] × [y_min, y_max] to 1.

    Row by row, the span between the edges' crossings is filled at once; only its two
    end pixels are tested (with the edge functions, so the result is exactly the
    per-pixel rule of :func:`rasterise_numpy`).
    """
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    if not (area > 0.0 or area < 0.0):  # degenerate, or NaN (behind the camera)
        return
    sign = 1.0 if area > 0.0 else -1.0
    x0 = max(int(np.ceil(min(ax, min(bx, cx)))), x_min)
    x1 = min(int(np.floor(max(ax, max(bx, cx)))), x_max)
    y0 = max(int(np.ceil(min(ay, min(by, cy)))), y_min)
    y1 = min(int(np.floor(max(ay, max(by, cy)))), y_max)
    # each edge bounds x on row y by rate · y + base: from below where its edge function
    # grows with x (kind 1), from above where it falls (−1); a horizontal edge (0) keeps
    # the row where rate · y + base ≥ 0 and empties it elsewhere
    r0, b0, k0 = _edge_bound(sign, ax, ay, bx, by)
    r1, b1, k1 = _edge_bound(sign, bx, by, cx, cy)
    r2, b2, k2 = _edge_bound(sign, cx, cy, ax, ay)
    for y in range(y0, y1 + 1):
        low, high = float(x0), float(x1)
        low, high = _apply_bound(low, high, r0 * y + b0, k0)
        low, high = _apply_bound(low, high, r1 * y + b1, k1)
        low, high = _apply_bound(low, high, r2 * y + b2, k2)
        if low > high + 1.0:  # empty (within a pixel, the end tests below decide)
            continue
        start = max(int(np.ceil(low)) - 1, x0)
        stop = min(int(np.floor(high)) + 1, x1)
        while start <= stop and not _inside(sign, ax, ay, bx, by, cx, cy, start, y):
            start += 1
        while stop >= start and not _inside(sign, ax, ay, bx, by, cx, cy, stop, y):
            stop -= 1
        for x in range(start, stop + 1):
            mask[y, x] = 1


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
