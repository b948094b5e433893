"""Points from several cameras: the least-squares point of rays, and dropping a view that
disagrees."""

import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.geometry.rigs import ring_rig
from pfmocap.geometry.triangulation import (
    nearest_point,
    triangulate,
    triangulate_many,
    view_errors,
)


def test_two_crossing_rays_meet_where_they_cross_and_skew_rays_at_their_midpoint():
    # the x axis and the line x = 1 along y cross at (1, 0, 0)
    assert np.allclose(nearest_point(np.array([[0, 0, 0], [1, -5, 0]]),
                                     np.array([[1, 0, 0], [0, 1, 0]])), [1, 0, 0])
    # lifted 2 m: the common perpendicular runs from (1, 0, 0) to (1, 0, 2), midpoint z = 1
    assert np.allclose(nearest_point(np.array([[0, 0, 0], [1, -5, 2]]),
                                     np.array([[1, 0, 0], [0, 1, 0]])), [1, 0, 1])
    # weights 3 : 1 pull it to a quarter of the way from the heavier ray
    assert np.allclose(nearest_point(np.array([[0, 0, 0], [1, -5, 2]]),
                                     np.array([[1, 0, 0], [0, 1, 0]]), np.array([3.0, 1.0])),
                       [1, 0, 0.5])
    with pytest.raises(InputError, match="parallel"):
        nearest_point(np.array([[0, 0, 0], [0, 1, 0]]), np.array([[1, 0, 0], [1, 0, 0]]))


@pytest.fixture()
def rig():
    cameras = list(ring_rig(4))
    distorted = cameras[1]
    cameras[1] = Camera(distorted.name, distorted.size, distorted.K,
                        np.array([-0.2, 0.05, 0.001, -0.001, 0]), distorted.R, distorted.t)
    return CameraRig(cameras)


def test_a_point_seen_by_four_cameras_one_distorted_is_found_exactly(rig):
    point = np.array([0.3, -0.2, 1.4])
    pixels = np.array([camera.project(point[None])[0] for camera in rig])
    found, kept = triangulate(rig, pixels)
    assert np.allclose(found, point, atol=1e-6) and kept.all()
    assert np.allclose(view_errors(rig, found, pixels), 0, atol=1e-6)


def test_a_view_that_disagrees_is_dropped_and_too_few_views_give_nothing(rig):
    point = np.array([-0.1, 0.4, 0.9])
    pixels = np.array([camera.project(point[None])[0] for camera in rig])
    pixels[2] += (80.0, -40.0)  # a wrong detection in cam3
    found, kept = triangulate(rig, pixels, min_views=3)
    assert list(kept) == [True, True, False, True]
    assert np.allclose(found, point, atol=1e-6)
    # kept with it, the point is pulled away (what the dropping prevents)
    assert np.linalg.norm(triangulate(rig, pixels, max_error=np.inf)[0] - point) > 0.05
    pixels[0] = np.nan  # not seen in cam1: two views agree, fewer than three
    found, kept = triangulate(rig, pixels, min_views=3)
    assert np.isnan(found).all() and not kept.any()
    found, kept = triangulate(rig, pixels, min_views=2)  # two may do: cam3 dropped again
    assert list(kept) == [False, True, False, True]
    assert np.allclose(found, point, atol=1e-6)


def test_many_points_at_once_equal_one_at_a_time(rig):
    """triangulate_many is triangulate vectorised: the same points and views kept, wrong
    views, unseen views, zero weights and points too few cameras agree on included."""
    generator = np.random.default_rng(3)
    points = generator.uniform((-0.5, -0.5, 0.1), (0.5, 0.5, 1.8), size=(200, 3))
    pixels = np.stack([camera.project(points) for camera in rig], axis=1)
    pixels += generator.normal(0, 0.5, pixels.shape)
    wrong = generator.random(pixels.shape[:2]) < 0.15
    pixels[wrong] += generator.uniform(-120, 120, (wrong.sum(), 2))
    pixels[generator.random(pixels.shape[:2]) < 0.15] = np.nan
    weights = generator.uniform(0.5, 1.5, pixels.shape[:2])
    weights[generator.random(weights.shape) < 0.05] = 0
    for min_views in (2, 3):
        found, kept = triangulate_many(rig, pixels, weights, min_views=min_views)
        for n in range(len(points)):
            one, one_kept = triangulate(rig, pixels[n], weights[n], min_views=min_views)
            assert np.array_equal(kept[n], one_kept)
            assert np.allclose(found[n], one, equal_nan=True, atol=1e-9)
        assert 0.3 < np.isfinite(found[:, 0]).mean() < 1.0  # some found, some not
