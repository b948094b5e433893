"""Silhouettes: filling projected triangles into a binary mask.

A pixel belongs to a triangle when its centre (integer coordinates, as in OpenCV)
lies inside or on the triangle. :func:`rasterise` is a numba kernel over each
triangle's bounding box; :func:`rasterise_packed` fills the same pixels a span a row
into bit-packed rows (what the silhouette likelihood counts); :func:`rasterise_numpy` is
the plain reference.
"""

from __future__ import annotations

import numba
import numpy as np

from pfmocap.errors import InputError
from pfmocap.vision.bits import set_span, words_for


@numba.njit(cache=True, inline="always")
def _triangle_box(ax, ay, bx, by, cx, cy, x_min, x_max, y_min, y_max):
    """A triangle's orientation (±1; 0 when degenerate or NaN) and the pixel box
    x0, x1, y0, y1 of its bounding box within [x_min, x_max] × [y_min, y_max]."""
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    sign = 1.0 if area > 0.0 else (-1.0 if area < 0.0 else 0.0)
    if sign == 0.0:
        return sign, 0, -1, 0, -1
    return (sign, max(int(np.ceil(min(ax, min(bx, cx)))), x_min),
            min(int(np.floor(max(ax, max(bx, cx)))), x_max),
            max(int(np.ceil(min(ay, min(by, cy)))), y_min),
            min(int(np.floor(max(ay, max(by, cy)))), y_max))


@numba.njit(cache=True, inline="always")
def fill_triangle(mask, ax, ay, bx, by, cx, cy, x_min, x_max, y_min, y_max, margin=0) -> None:
    """Set the pixels of one triangle within [x_min, x_max] × [y_min, y_max] to 1 (pixel
    (x, y) at mask[y + margin, x + margin]: a mask with a margin of zeros all round).

    Every pixel centre of the triangle's bounding box is tested with the three edge
    functions, each written as :func:`rasterise_numpy` writes it (so the result is
    exactly its per-pixel rule), without branches: the row loop vectorises. At the
    likelihood's pyramid levels a triangle covers a few pixels, and into a byte mask this
    costs a third less than filling spans between the edges' crossings and testing their
    ends (into bit-packed rows spans win: :func:`fill_triangle_bits`).
    """
    sign, x0, x1, y0, y1 = _triangle_box(ax, ay, bx, by, cx, cy, x_min, x_max, y_min, y_max)
    if sign == 0.0:  # degenerate, or NaN (behind the camera)
        return
    rise_ab, rise_bc, rise_ca = by - ay, cy - by, ay - cy
    for y in range(y0, y1 + 1):
        # the edge function of p → q at (x, y): (qx − px)(y − py) − (qy − py)(x − px)
        run_ab, run_bc, run_ca = (bx - ax) * (y - ay), (cx - bx) * (y - by), (ax - cx) * (y - cy)
        row = mask[y + margin]
        for x in range(x0, x1 + 1):
            inside = _covers(x, sign, ax, bx, cx, run_ab, run_bc, run_ca, rise_ab, rise_bc,
                             rise_ca)
            row[x + margin] |= np.uint8(inside)


@numba.njit(cache=True, inline="always")
def _covers(x, sign, ax, bx, cx, run_ab, run_bc, run_ca, rise_ab, rise_bc, rise_ca):
    """Whether pixel x of a row lies inside or on a triangle: its three edge functions
    (q_x − p_x)(y − p_y) − (q_y − p_y)(x − p_x), ``run`` the first product and ``rise``
    q_y − p_y, all of the triangle's orientation ``sign`` or zero."""
    return ((sign * (run_ab - rise_ab * (x - ax)) >= 0.0)
            & (sign * (run_bc - rise_bc * (x - bx)) >= 0.0)
            & (sign * (run_ca - rise_ca * (x - cx)) >= 0.0))


@numba.njit(cache=True, inline="always")
def _covers4(x, sign, ax, bx, cx, dx, run_ab, run_bc, run_cd, run_da, rise_ab, rise_bc,
             rise_cd, rise_da):
    """:func:`_covers` of a convex quadrilateral a b c d (for a triangle, d = c: the edge
    c → d is then zero everywhere)."""
    return (_covers(x, sign, ax, bx, cx, run_ab, run_bc, run_cd, rise_ab, rise_bc, rise_cd)
            & (sign * (run_da - rise_da * (x - dx)) >= 0.0))


@numba.njit(cache=True, inline="always")
def _bound(low, high, y, sign, px, py, rise, slope, run):
    """Narrow a row's span [low, high] by one edge p → q: its crossing of the row (an
    estimate: the caller tests the ends exactly), or empty where the edge is level and
    the row on its outer side."""
    turn = sign * rise
    if turn > 0.0:
        high = min(high, px + slope * (y - py))
    elif turn < 0.0:
        low = max(low, px + slope * (y - py))
    elif sign * run < 0.0:
        low = np.inf
    return low, high


@numba.njit(cache=True, inline="always")
def _slope(px, qx, rise):
    return (qx - px) / rise if rise != 0.0 else 0.0


#: a span's end is tested pixel by pixel where an edge crosses the row within NEAR of a
#: pixel centre, or where a corner lies FAR from the origin: elsewhere the crossing's
#: rounding (~1e-16 of the coordinates) cannot change which side a pixel is on
NEAR, FAR = 1e-6, 1e6


@numba.njit(cache=True, inline="always")
def _fill_convex_bits(rows, sign, ax, ay, bx, by, cx, cy, dx, dy, x0, x1, y0, y1,
                      margin) -> None:
    """Set the pixels of the convex quadrilateral a b c d of orientation ``sign`` within
    the box [x0, x1] × [y0, y1], a span a row (see :func:`fill_triangle_bits`)."""
    rise_ab, rise_bc, rise_cd, rise_da = by - ay, cy - by, dy - cy, ay - dy
    slope_ab, slope_bc = _slope(ax, bx, rise_ab), _slope(bx, cx, rise_bc)
    slope_cd, slope_da = _slope(cx, dx, rise_cd), _slope(dx, ax, rise_da)
    # far from the picture, rounding may move a crossing by more than NEAR
    careful = max(max(max(abs(ax), abs(ay)), max(abs(bx), abs(by))),
                  max(max(abs(cx), abs(cy)), max(abs(dx), abs(dy)))) > FAR
    for y in range(y0, y1 + 1):
        run_ab, run_bc = (bx - ax) * (y - ay), (cx - bx) * (y - by)
        run_cd, run_da = (dx - cx) * (y - cy), (ax - dx) * (y - dy)
        low, high = -np.inf, np.inf
        low, high = _bound(low, high, y, sign, ax, ay, rise_ab, slope_ab, run_ab)
        low, high = _bound(low, high, y, sign, bx, by, rise_bc, slope_bc, run_bc)
        low, high = _bound(low, high, y, sign, cx, cy, rise_cd, slope_cd, run_cd)
        low, high = _bound(low, high, y, sign, dx, dy, rise_da, slope_da, run_da)
        first, last = x0, x1  # a crossing a pixel or more outside the box needs no test
        test_first = test_last = careful  # then every pixel from the box's ends inwards
        if not careful:
            if low > high + 1.0:
                continue
            if low > x0 - 1.0:
                first = int(np.ceil(low))
                test_first = first - low < NEAR or first - low > 1.0 - NEAR
            if high < x1 + 1.0:
                last = int(np.floor(high))
                test_last = high - last < NEAR or high - last > 1.0 - NEAR
        if test_first:
            while first > x0 and _covers4(first - 1, sign, ax, bx, cx, dx, run_ab, run_bc,
                                          run_cd, run_da, rise_ab, rise_bc, rise_cd, rise_da):
                first -= 1
            while first <= last and not _covers4(first, sign, ax, bx, cx, dx, run_ab, run_bc,
                                                 run_cd, run_da, rise_ab, rise_bc, rise_cd,
                                                 rise_da):
                first += 1
        if test_last:
            while last < x1 and _covers4(last + 1, sign, ax, bx, cx, dx, run_ab, run_bc,
                                         run_cd, run_da, rise_ab, rise_bc, rise_cd, rise_da):
                last += 1
            while last >= first and not _covers4(last, sign, ax, bx, cx, dx, run_ab, run_bc,
                                                 run_cd, run_da, rise_ab, rise_bc, rise_cd,
                                                 rise_da):
                last -= 1
        if first <= last:
            set_span(rows, y + margin, first, last)


@numba.njit(cache=True, inline="always")
def fill_triangle_bits(rows, ax, ay, bx, by, cx, cy, x_min, x_max, y_min, y_max,
                       margin=1) -> None:
    """:func:`fill_triangle` into bit-packed rows (:mod:`pfmocap.vision.bits`; pixel row y
    at rows[y + margin]): the same pixels, set a span a row. Each span's ends come from the
    edges' crossings; where one lies within NEAR of a pixel centre, that end is moved
    until the exact per-pixel rule holds (each edge function is monotonic along a row in
    floating point too, so the pixels inside are one interval)."""
    sign, x0, x1, y0, y1 = _triangle_box(ax, ay, bx, by, cx, cy, x_min, x_max, y_min, y_max)
    if sign == 0.0:  # degenerate, or NaN (behind the camera)
        return
    _fill_convex_bits(rows, sign, ax, ay, bx, by, cx, cy, cx, cy, x0, x1, y0, y1, margin)


@numba.njit(cache=True, inline="always")
def _turn(ax, ay, bx, by, cx, cy):
    """(b − a) × (c − b): positive where a b c turns counter-clockwise (y down: clockwise
    on screen)."""
    return (bx - ax) * (cy - by) - (by - ay) * (cx - bx)


@numba.njit(cache=True, inline="always")
def fill_quad_bits(rows, ax, ay, bx, by, cx, cy, dx, dy, x_min, x_max, y_min, y_max,
                   margin=1) -> None:
    """The quadrilateral a b c d into bit-packed rows: where it is convex (its four turns of
    one sign), the pixels inside or on all four edges; otherwise (or degenerate, or NaN)
    those of the triangles a b c and a c d (:func:`rasterise_quads_numpy`). One span
    filler serves both cases (a loop over the pieces), so that a kernel inlining this
    compiles it once, not three times."""
    t0, t1 = _turn(ax, ay, bx, by, cx, cy), _turn(bx, by, cx, cy, dx, dy)
    t2, t3 = _turn(cx, cy, dx, dy, ax, ay), _turn(dx, dy, ax, ay, bx, by)
    convex = (t0 > 0.0 and t1 > 0.0 and t2 > 0.0 and t3 > 0.0) or \
        (t0 < 0.0 and t1 < 0.0 and t2 < 0.0 and t3 < 0.0)
    for piece in range(1 if convex else 2):
        if convex:  # a b c d
            qx, qy, rx, ry, sx, sy = bx, by, cx, cy, dx, dy
            sign = 1.0 if t0 > 0.0 else -1.0
            x0 = max(int(np.ceil(min(min(ax, bx), min(cx, dx)))), x_min)
            x1 = min(int(np.floor(max(max(ax, bx), max(cx, dx)))), x_max)
            y0 = max(int(np.ceil(min(min(ay, by), min(cy, dy)))), y_min)
            y1 = min(int(np.floor(max(max(ay, by), max(cy, dy)))), y_max)
        else:  # a b c, then a c d (the last corner repeated: a triangle)
            if piece == 0:
                qx, qy, rx, ry = bx, by, cx, cy
            else:
                qx, qy, rx, ry = cx, cy, dx, dy
            sx, sy = rx, ry
            sign, x0, x1, y0, y1 = _triangle_box(ax, ay, qx, qy, rx, ry, x_min, x_max, y_min,
                                                 y_max)
            if sign == 0.0:  # degenerate, or NaN (behind the camera)
                continue
        _fill_convex_bits(rows, sign, ax, ay, qx, qy, rx, ry, sx, sy, x0, x1, y0, y1, margin)


@numba.njit(cache=True)
def _fill_triangles(pixels: np.ndarray, faces: np.ndarray, mask: np.ndarray) -> None:
    height, width = mask.shape
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        fill_triangle(mask, pixels[a, 0], pixels[a, 1], pixels[b, 0], pixels[b, 1],
                      pixels[c, 0], pixels[c, 1], 0, width - 1, 0, height - 1)


@numba.njit(cache=True)
def _fill_triangles_bits(pixels: np.ndarray, faces: np.ndarray, rows: np.ndarray,
                         width: int) -> None:
    height = rows.shape[0] - 2
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        fill_triangle_bits(rows, pixels[a, 0], pixels[a, 1], pixels[b, 0], pixels[b, 1],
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


def rasterise_packed(pixels: np.ndarray, faces: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """:func:`rasterise` of one image (``pixels`` (V, 2)) into bit-packed rows (height + 2,
    words) with a zero row above and below (:mod:`pfmocap.vision.bits`), as the
    silhouette likelihood fills them."""
    pixels, faces = _checked(pixels, faces, size)
    if pixels.ndim != 2:
        raise InputError(f"pixels must be (V, 2) for one packed image, got {pixels.shape}")
    width, height = size
    rows = np.zeros((height + 2, words_for(width)), dtype=np.uint64)
    _fill_triangles_bits(pixels, faces, rows, width)
    return rows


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


def _is_convex(quad: np.ndarray) -> tuple[bool, float]:
    """Whether a quadrilateral (4, 2) turns one way at all four corners, and which."""
    turns = [(quad[(i + 1) % 4, 0] - quad[i, 0]) * (quad[(i + 2) % 4, 1] - quad[(i + 1) % 4, 1])
             - (quad[(i + 1) % 4, 1] - quad[i, 1]) * (quad[(i + 2) % 4, 0] - quad[(i + 1) % 4, 0])
             for i in range(4)]
    positive, negative = all(t > 0 for t in turns), all(t < 0 for t in turns)
    return positive or negative, 1.0 if positive else -1.0


def rasterise_quads_numpy(quads: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The plain reference for quadrilaterals ``quads`` (Q, 4, 2): a convex one covers the
    pixel centres inside or on its four edges, any other those of its triangles
    (0, 1, 2) and (0, 2, 3) (:func:`rasterise_numpy`)."""
    quads = np.asarray(quads, dtype=np.float64)
    if quads.ndim != 3 or quads.shape[1:] != (4, 2):
        raise InputError(f"quads must be (Q, 4, 2), got shape {quads.shape}")
    width, height = size
    ys, xs = np.mgrid[0:height, 0:width]
    mask = np.zeros((height, width), dtype=bool)
    for quad in quads:
        convex, sign = _is_convex(quad)
        if not convex:
            mask |= rasterise_numpy(quad, np.array([[0, 1, 2], [0, 2, 3]]), size)
            continue
        inside = np.ones_like(mask)
        for p, q in zip(quad, np.roll(quad, -1, axis=0), strict=True):
            inside &= sign * ((q[0] - p[0]) * (ys - p[1]) - (q[1] - p[1]) * (xs - p[0])) >= 0
        mask |= inside
    return mask


@numba.njit(cache=True)
def _fill_quads_bits(quads: np.ndarray, rows: np.ndarray, width: int) -> None:
    height = rows.shape[0] - 2
    for q in range(quads.shape[0]):
        fill_quad_bits(rows, quads[q, 0, 0], quads[q, 0, 1], quads[q, 1, 0], quads[q, 1, 1],
                       quads[q, 2, 0], quads[q, 2, 1], quads[q, 3, 0], quads[q, 3, 1],
                       0, width - 1, 0, height - 1)


def rasterise_quads_packed(quads: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """:func:`rasterise_quads_numpy`'s pixels into bit-packed rows (height + 2, words), as
    the silhouette likelihood fills them."""
    quads = np.ascontiguousarray(quads, dtype=np.float64)
    if quads.ndim != 3 or quads.shape[1:] != (4, 2):
        raise InputError(f"quads must be (Q, 4, 2), got shape {quads.shape}")
    width, height = size
    rows = np.zeros((height + 2, words_for(width)), dtype=np.uint64)
    _fill_quads_bits(quads, rows, width)
    return rows


def intersection_over_union(a: np.ndarray, b: np.ndarray) -> float:
    """|a ∩ b| / |a ∪ b| of two masks (1 when both are empty)."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union
