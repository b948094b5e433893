"""Triangle filling against a plain reference, OpenCV's polygon filling and areas by hand."""

import cv2
import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.vision.bits import unpack_rows
from pfmocap.vision.raster import (
    _is_convex,
    intersection_over_union,
    rasterise,
    rasterise_numpy,
    rasterise_packed,
    rasterise_quads_numpy,
    rasterise_quads_packed,
)


def test_kernel_equals_the_reference_on_random_triangles():
    rng = np.random.default_rng(0)
    pixels = rng.uniform(-20, 100, (60, 2))
    faces = rng.integers(0, 60, (40, 3))
    np.testing.assert_array_equal(rasterise(pixels, faces, (90, 70)),
                                  rasterise_numpy(pixels, faces, (90, 70)))


def test_square_area_by_hand_and_agrees_with_opencv():
    # the square [10.5, 50.5] × [20.5, 40.5] holds the pixel centres 11..50 × 21..40
    square = np.array([[10.5, 20.5], [50.5, 20.5], [50.5, 40.5], [10.5, 40.5]])
    mask = rasterise(square, np.array([[0, 1, 2], [0, 2, 3]]), (64, 48))
    assert mask.sum() == 40 * 20 and mask[21:41, 11:51].all()
    rng = np.random.default_rng(1)
    for _ in range(5):
        triangle = rng.uniform(5, 200, (3, 2))
        ours = rasterise(triangle, np.array([[0, 1, 2]]), (210, 210))
        theirs = np.zeros((210, 210), np.uint8)
        cv2.fillConvexPoly(theirs, np.round(triangle * 16).astype(np.int32), 1, cv2.LINE_8,
                           shift=4)
        # OpenCV fills every pixel the edges touch: a superset, by at most a one-pixel rim
        perimeter = np.linalg.norm(triangle - np.roll(triangle, 1, axis=0), axis=1).sum()
        theirs = theirs.astype(bool)
        assert not (ours & ~theirs).any() and (theirs & ~ours).sum() < perimeter


def test_batches_and_points_behind_the_camera():
    triangle = np.array([[[1.0, 1], [30, 1], [1, 30]], [[1.0, 1], [np.nan, 1], [1, 30]]])
    masks = rasterise(triangle, np.array([[0, 1, 2]]), (32, 32))
    assert masks.shape == (2, 32, 32) and masks[0].sum() > 400 and masks[1].sum() == 0


def test_bad_input_is_named():
    with pytest.raises(InputError, match="faces index"):
        rasterise(np.zeros((3, 2)), np.array([[0, 1, 3]]), (8, 8))
    with pytest.raises(InputError, match="pixels"):
        rasterise(np.zeros((3, 3)), np.array([[0, 1, 2]]), (8, 8))


def test_intersection_over_union_by_hand():
    a, b = np.zeros((10, 10), bool), np.zeros((10, 10), bool)
    a[:, :6], b[:, 4:] = True, True  # 60 and 60 pixels sharing 20
    assert intersection_over_union(a, b) == pytest.approx(20 / 100)
    assert intersection_over_union(a & False, b & False) == 1.0


def _corners(kind: str, size: int, rng) -> np.ndarray:
    if kind == "integer":  # pixel centres exactly on edges and corners
        return rng.integers(-3, size + 3, (30, 2)).astype(float)
    if kind == "half":
        return rng.integers(-6, 2 * size, (30, 2)) / 2.0
    if kind == "slivers":
        return np.repeat(rng.uniform(0, size, (10, 2)), 3, axis=0) + rng.normal(0, 0.01, (30, 2))
    corners = rng.uniform(-20, size + 20, (30, 2))
    if kind == "far":  # corners near a camera's plane project anywhere
        corners *= np.where(rng.random((30, 1)) < 0.2, 10 ** rng.uniform(5, 12, (30, 1)), 1)
    return corners


@pytest.mark.parametrize("kind", ["uniform", "integer", "half", "slivers", "far"])
def test_packed_rows_hold_exactly_the_reference_pixels(kind):
    rng = np.random.default_rng(len(kind))
    for _ in range(40):
        width, height = int(rng.integers(5, 200)), int(rng.integers(5, 150))
        pixels = _corners(kind, max(width, height), rng)
        faces = rng.integers(0, 30, (25, 3))
        rows = rasterise_packed(pixels, faces, (width, height))
        assert not rows[0].any() and not rows[-1].any()
        assert not unpack_rows(rows, (rows.shape[1] - 2) * 64)[:, width:].any()
        np.testing.assert_array_equal(unpack_rows(rows[1:-1], width),
                                      rasterise_numpy(pixels, faces, (width, height)))


@pytest.mark.parametrize("kind", ["uniform", "integer", "half", "slivers", "far"])
def test_packed_quads_hold_exactly_the_reference_pixels(kind):
    rng = np.random.default_rng(10 + len(kind))
    convex = 0
    for _ in range(40):
        width, height = int(rng.integers(5, 200)), int(rng.integers(5, 150))
        size = max(width, height)
        # convex quads (a box's corners, sheared) and arbitrary ones
        centre = rng.uniform(0, size, (12, 1, 2))
        box = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * rng.uniform(0.3, 20, (12, 1, 2))
        box = box @ np.linalg.qr(rng.normal(size=(2, 2)))[0] + centre
        quads = np.concatenate([box, _corners(kind, size, rng)[:28].reshape(7, 4, 2)])
        if kind in ("integer", "half"):
            quads[:12] = np.round(quads[:12] * 2) / 2
        rows = rasterise_quads_packed(quads, (width, height))
        np.testing.assert_array_equal(unpack_rows(rows[1:-1], width),
                                      rasterise_quads_numpy(quads, (width, height)))
        convex += sum(_is_convex(q)[0] for q in quads)
    assert convex > 300  # most of the boxes (rounding can fold the smallest)


def test_a_convex_quad_covers_its_triangles_pixels():
    # away from the diagonal the two rules agree; a square by hand
    square = np.array([[[10.5, 20.5], [50.5, 20.5], [50.5, 40.5], [10.5, 40.5]]])
    mask = rasterise_quads_numpy(square, (64, 48))
    assert mask.sum() == 40 * 20 and mask[21:41, 11:51].all()
    np.testing.assert_array_equal(mask, rasterise(square[0], np.array([[0, 1, 2], [0, 2, 3]]),
                                                  (64, 48)))
