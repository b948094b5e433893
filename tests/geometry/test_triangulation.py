"""Points from several cameras: the least-squares point of rays, and dropping a view that
disagrees."""

import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.geometry.rigs import ring_rig
from pfmocap.geometry.triangulation import nearest_point, triangulate, view_errors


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
