"""Edges, distance maps and pyramids, against geometry by hand."""

import numpy as np

from pfmocap.vision.edges import (
    canny_edges,
    distance_to,
    gradient_magnitude,
    mask_boundary,
    mask_pyramid,
    pyramid,
)


def test_a_vertical_step_has_its_gradient_and_edges_on_the_step():
    image = np.zeros((40, 40), np.uint8)
    image[:, 20:] = 200
    magnitude = gradient_magnitude(image, blur_sigma=0)
    # Sobel 3×3, (1, 2, 1) ⊗ (−1, 0, 1), across a step of 200: 200 × 4 on the two columns
    np.testing.assert_allclose(magnitude[10:30, 19:21], 800.0, rtol=1e-6)
    assert magnitude[:, :18].max() == 0 and magnitude[:, 22:].max() == 0
    edges = canny_edges(image)
    assert edges[5:35, 19:21].any(axis=1).all() and not edges[:, :17].any()


def test_distances_by_hand():
    mask = np.zeros((30, 30), bool)
    mask[10:20, 10:20] = True
    distance = distance_to(mask)
    assert distance[15, 15] == 0 and distance[15, 25] == 6 and distance[5, 15] == 5
    assert abs(distance[5, 5] - np.hypot(5, 5)) < 0.01
    assert distance_to(np.zeros((4, 4), bool)).min() > 5  # an empty mask is far everywhere
    boundary = mask_boundary(mask)
    assert boundary.sum() == 36 and not boundary[11:19, 11:19].any()


def test_pyramids_halve():
    image = np.zeros((480, 640), np.uint8)
    sizes = [level.shape for level in pyramid(image, 4)]
    assert sizes == [(480, 640), (240, 320), (120, 160), (60, 80)]
    mask = np.zeros((10, 10), bool)
    mask[2:8, 2:8] = True
    small = mask_pyramid(mask, 2)[1]
    assert small.shape == (5, 5) and small[1:4, 1:4].all() and small.sum() == 9
