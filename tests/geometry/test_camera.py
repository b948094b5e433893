"""Cameras against OpenCV's own projection and undistortion, and geometry by hand."""

import cv2
import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.geometry.rotations import expmap_to_matrix


def random_camera(rng, distortion) -> Camera:
    K = np.array([[rng.uniform(400, 900), 0, rng.uniform(300, 340)],
                  [0, rng.uniform(400, 900), rng.uniform(220, 260)], [0, 0, 1]])
    R = expmap_to_matrix(rng.normal(0, 0.5, 3))
    return Camera("c", (640, 480), K, distortion, R, rng.normal(0, 0.3, 3) + (0, 0, 4))


@pytest.mark.parametrize("n_coefficients", [4, 5, 8])
def test_projection_equals_opencv(n_coefficients):
    rng = np.random.default_rng(n_coefficients)
    dist = rng.normal(0, 0.05, n_coefficients)
    camera = random_camera(rng, dist)
    points = rng.normal(0, 0.6, (500, 3))
    rvec, _ = cv2.Rodrigues(camera.R)
    expected, _ = cv2.projectPoints(points, rvec, camera.t, camera.K, dist)
    np.testing.assert_allclose(camera.project(points), expected[:, 0], atol=1e-6)
    batched = camera.project(points.reshape(5, 10, 10, 3))
    np.testing.assert_allclose(batched.reshape(-1, 2), expected[:, 0], atol=1e-6)


@pytest.mark.parametrize("n_coefficients", [5, 8])
def test_the_kernels_projection_equals_opencv(n_coefficients):
    """:func:`pixel_of`, through which the compiled likelihoods project, against OpenCV,
    with the points' depths."""
    import numba

    from pfmocap.geometry.camera import camera_scalars, pixel_of

    @numba.njit
    def project_all(K, dist, R, t, points):
        camera = camera_scalars(K, dist, R, t)
        out = np.empty((len(points), 3))
        for i in range(len(points)):
            out[i, 0], out[i, 1], out[i, 2] = pixel_of(camera, points[i, 0], points[i, 1],
                                                       points[i, 2])
        return out

    rng = np.random.default_rng(10 + n_coefficients)
    dist = rng.normal(0, 0.05, n_coefficients)
    camera = random_camera(rng, dist)
    points = rng.normal(0, 0.6, (300, 3))
    rvec, _ = cv2.Rodrigues(camera.R)
    expected, _ = cv2.projectPoints(points, rvec, camera.t, camera.K, dist)
    found = project_all(camera.K, camera.distortion, camera.R, camera.t, points)
    np.testing.assert_allclose(found[:, :2], expected[:, 0], atol=1e-6)
    np.testing.assert_allclose(found[:, 2], camera.to_camera(points)[:, 2])


def test_undistortion_and_rays_invert_projection():
    rng = np.random.default_rng(3)
    dist = np.array([-0.2, 0.05, 0.001, -0.002, 0.01])
    camera = random_camera(rng, dist)
    points = rng.normal(0, 0.5, (200, 3))
    pixels = camera.project(points)
    expected = cv2.undistortPoints(pixels[:, None], camera.K, dist)[:, 0]
    np.testing.assert_allclose(camera.normalised(pixels), expected, atol=1e-6)
    centre, direction = camera.ray(pixels)
    to_points = points - centre
    cosine = np.sum(to_points * direction, axis=1) / np.linalg.norm(to_points, axis=1)
    np.testing.assert_allclose(cosine, 1.0, atol=1e-9)


def test_look_at_by_hand():
    camera = Camera.look_at("front", position=(0, -4, 1), target=(0, 0, 1), size=(640, 480),
                            focal=500)
    np.testing.assert_allclose(camera.centre, (0, -4, 1), atol=1e-12)
    centre_pixel = ((640 - 1) / 2, (480 - 1) / 2)
    np.testing.assert_allclose(camera.project(np.array([0, 0, 1.0])), centre_pixel, atol=1e-9)
    # one metre to the world's +x is to the right, one up is up in the image, at 4 m depth
    np.testing.assert_allclose(camera.project(np.array([1, 0, 1.0])),
                               (centre_pixel[0] + 125, centre_pixel[1]), atol=1e-9)
    np.testing.assert_allclose(camera.project(np.array([0, 0, 2.0])),
                               (centre_pixel[0], centre_pixel[1] - 125), atol=1e-9)
    assert np.isnan(camera.project(np.array([0, -5, 1.0]))).all()  # behind the camera


def test_rig_by_name_and_index():
    cameras = [Camera.look_at(f"c{i}", (4 * np.cos(a), 4 * np.sin(a), 1.5), (0, 0, 1))
               for i, a in enumerate(np.linspace(0, 2 * np.pi, 4, endpoint=False))]
    rig = CameraRig(cameras)
    assert rig["c2"] is rig[2] and rig.names == ["c0", "c1", "c2", "c3"]
    assert rig.project(np.zeros((7, 3))).shape == (4, 7, 2)
    with pytest.raises(InputError, match="no camera named 'c9'"):
        rig["c9"]
    with pytest.raises(InputError, match="unique"):
        CameraRig([cameras[0], cameras[0]])


def test_bad_cameras_are_named():
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    with pytest.raises(InputError, match="camera 'x'.*rotation"):
        Camera("x", (640, 480), K, R=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InputError, match="camera 'x'.*camera matrix"):
        Camera("x", (640, 480), K[:2])
    with pytest.raises(InputError, match="distortion"):
        Camera("x", (640, 480), K, distortion=[0.1, 0.2, 0.3])
    with pytest.raises(InputError, match="camera 'x': the camera matrix must be finite"):
        Camera("x", (640, 480), np.where(K == 500.0, np.nan, K))
    with pytest.raises(InputError, match="camera 'x': t must be finite"):
        Camera("x", (640, 480), K, t=[0.0, np.inf, 3.0])
    with pytest.raises(InputError, match="camera 'x': R must be finite"):
        Camera("x", (640, 480), K, R=np.full((3, 3), np.nan))
