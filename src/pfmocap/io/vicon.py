"""Vicon calibrations (``.xcp``, XML: Nexus / Shogun), read into a :class:`CameraRig`.

Per ``<Camera>`` (``DEVICEID``, ``SENSOR_SIZE`` "w h", ``PIXEL_ASPECT_RATIO``, and ``SYSTEM="DV"``
or ``ISDV="1"`` or a ``TYPE`` with "Video" for video cameras), the first
``KeyFrames/KeyFrame`` holds ``FOCAL_LENGTH`` (pixels), ``PRINCIPAL_POINT`` (pixels),
``ORIENTATION`` — a unit quaternion x y z w whose rotation matrix is the world → camera
rotation with OpenCV's axes — and ``POSITION``, the camera centre in mm (so t = -R · centre),
as Pose2Sim's converter reads them.

``VICON_RADIAL2`` = "<model> cx cy k1 k2 [k3]" is Vicon's radial *correction*, in pixels about
its own centre: undistorted = c + (1 + k1 r² + k2 r⁴ + k3 r⁶)(distorted - c), r the distorted
radius (y scaled by the pixel aspect ratio). OpenCV's model runs the other way, so the reader fits
OpenCV's k1, k2, p1, p2, k3 to it over the image (least squares) and refuses a lens the fit
cannot follow within :data:`DISTORTION_FIT_TOLERANCE` pixels.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.io.calibration_fields import checked_camera, finite_field, natural_order
from pfmocap.io.qualisys import parse_xml

DISTORTION_FIT_TOLERANCE = 0.5  # pixels: the worst disagreement allowed between the two models


#: the most pixels an image may have along one side
MAX_PIXELS = 100_000


def _numbers(element: ElementTree.Element, key: str, count: int | tuple[int, ...],
             where: str) -> np.ndarray:
    text = element.get(key)
    if text is None:
        raise InputError(f"{where}: missing {key}")
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise InputError(f"{where}: {key}={text!r} is not a list of numbers") from None
    counts = (count,) if isinstance(count, int) else count
    if len(values) not in counts:
        raise InputError(f"{where}: {key} must have {' or '.join(map(str, counts))} numbers, "
                         f"got {len(values)}")
    return finite_field(values, where, key)


def quaternion_to_matrix(quaternion: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w), Hamilton's convention."""
    x, y, z, w = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def vicon_undistort(pixels: np.ndarray, centre: np.ndarray, k: np.ndarray,
                    aspect: float = 1.0) -> np.ndarray:
    """Vicon's radial correction of distorted pixels (..., 2): the undistorted pixels."""
    d = np.asarray(pixels, dtype=float) - centre
    d[..., 1] *= aspect
    r2 = (d * d).sum(-1, keepdims=True)
    d = d * (1 + r2 * (k[0] + r2 * (k[1] + r2 * k[2])))
    d[..., 1] /= aspect
    return d + centre


def fit_opencv_distortion(K: np.ndarray, size: tuple[int, int], centre: np.ndarray,
                          k: np.ndarray, aspect: float, where: str) -> np.ndarray:
    """OpenCV's (k1, k2, p1, p2, k3) that best reproduce Vicon's radial correction."""
    width, height = size
    u, v = np.meshgrid(np.linspace(0, width - 1, 41), np.linspace(0, height - 1, 41))
    distorted = np.stack([u.ravel(), v.ravel()], -1)
    undistorted = vicon_undistort(distorted, centre, k, aspect)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    xu, yu = (undistorted[:, 0] - cx) / fx, (undistorted[:, 1] - cy) / fy
    xd, yd = (distorted[:, 0] - cx) / fx, (distorted[:, 1] - cy) / fy
    r2 = xu * xu + yu * yu
    # x_d - x_u = x_u (k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2x²), likewise y
    A = np.concatenate([np.stack([xu * r2, xu * r2**2, 2 * xu * yu, r2 + 2 * xu**2, xu * r2**3]),
                        np.stack([yu * r2, yu * r2**2, r2 + 2 * yu**2, 2 * xu * yu, yu * r2**3])],
                       axis=1).T * np.repeat([fx, fy], r2.size)[:, None]
    b = np.concatenate([(xd - xu) * fx, (yd - yu) * fy])
    if not (np.isfinite(A).all() and np.isfinite(b).all()):
        raise InputError(f"{where}: VICON_RADIAL2 gives no finite correction over the image")
    try:
        coefficients, *_ = np.linalg.lstsq(A, b, rcond=None)
    except np.linalg.LinAlgError:
        raise InputError(f"{where}: VICON_RADIAL2 cannot be fitted by OpenCV's distortion "
                         "model") from None
    worst = float(np.abs(A @ coefficients - b).max())
    if worst > DISTORTION_FIT_TOLERANCE:
        raise InputError(f"{where}: VICON_RADIAL2 cannot be expressed in OpenCV's distortion "
                         f"model within {DISTORTION_FIT_TOLERANCE} px (worst {worst:.2f} px)")
    k1, k2, p1, p2, k3 = coefficients
    return np.array([k1, k2, p1, p2, k3])


def _is_video(element: ElementTree.Element) -> bool:
    return (element.get("SYSTEM", "").upper() == "DV" or element.get("ISDV") == "1"
            or "video" in element.get("TYPE", "").lower())


def read_vicon_camera(element: ElementTree.Element, where: str,
                      image_size: tuple[int, int] | None = None) -> Camera:
    """One calibrated ``<Camera>`` element of an ``.xcp`` file."""
    name = element.get("DEVICEID") or element.get("USERID") or element.get("NAME")
    keyframe = element.find("KeyFrames/KeyFrame")
    if keyframe is None:
        raise InputError(f"{where}: no KeyFrames/KeyFrame (the camera is not calibrated)")
    sensor = _numbers(element, "SENSOR_SIZE", 2, where)
    aspect = float(_numbers(element, "PIXEL_ASPECT_RATIO", 1, where)[0]) \
        if "PIXEL_ASPECT_RATIO" in element.attrib else 1.0
    if aspect <= 0:
        raise InputError(f"{where}: PIXEL_ASPECT_RATIO must be positive, got {aspect}")
    size = sensor if image_size is None else np.asarray(image_size, dtype=float)
    if not np.all((size >= 1) & (size <= MAX_PIXELS)):
        raise InputError(f"{where}: an image of {size.tolist()} pixels (SENSOR_SIZE, or the "
                         f"videos' size) is not one")
    offset = (sensor - size) / 2  # a video cropped about the sensor's centre
    focal = float(_numbers(keyframe, "FOCAL_LENGTH", 1, where)[0])
    principal = _numbers(keyframe, "PRINCIPAL_POINT", 2, where) - offset
    K = np.array([[focal, 0.0, principal[0]], [0.0, focal / aspect, principal[1]],
                  [0.0, 0.0, 1.0]])
    quaternion = _numbers(keyframe, "ORIENTATION", 4, where)
    if not 0.9 < np.linalg.norm(quaternion) < 1.1:
        raise InputError(f"{where}: ORIENTATION {quaternion.tolist()} is not a unit quaternion")
    R = quaternion_to_matrix(quaternion)
    centre = _numbers(keyframe, "POSITION", 3, where) / 1000.0
    size = (int(round(size[0])), int(round(size[1])))
    distortion = np.zeros(5)
    text = keyframe.get("VICON_RADIAL2")
    if text is not None:
        tokens = text.split()
        if tokens and not tokens[0].lstrip("+-").replace(".", "", 1).isdigit():
            tokens = tokens[1:]  # the model's name
        try:
            numbers = [float(v) for v in tokens]
        except ValueError:
            raise InputError(f"{where}: VICON_RADIAL2={text!r} is not '<model> cx cy k1 k2 "
                             "[k3]'") from None
        values = finite_field(numbers, where, "VICON_RADIAL2")
        if values.size not in (4, 5):
            raise InputError(f"{where}: VICON_RADIAL2={text!r} is not '<model> cx cy k1 k2 "
                             "[k3]'")
        k = np.zeros(3)
        k[:values.size - 2] = values[2:]
        if np.any(k != 0):
            distortion = fit_opencv_distortion(K, size, values[:2] - offset, k, aspect, where)
    return checked_camera(where, name, size=size, K=K, distortion=distortion, R=R, t=-R @ centre)


def read_vicon(path: str | os.PathLike, image_size: tuple[int, int] | None = None,
               video_only: bool = True) -> CameraRig:
    """The calibrated video cameras of a Vicon ``.xcp`` file, named by ``DEVICEID``, in natural
    order (metres, OpenCV's camera axes).

    ``image_size``: the videos' (width, height) where they are a centred crop of the sensor
    (default: ``SENSOR_SIZE``). ``video_only=False`` reads the marker cameras as well.
    """
    path = Path(path)
    root = parse_xml(path, "Vicon .xcp")
    elements = root.iter("Camera")
    cameras = []
    seen = 0
    for index, element in enumerate(elements):
        seen += 1
        name = element.get("DEVICEID") or element.get("USERID") or element.get("NAME")
        if not name:
            raise InputError(f"{path}: camera {index + 1} has no DEVICEID")
        if video_only and not _is_video(element):
            continue
        if element.find("KeyFrames/KeyFrame") is None:
            continue  # not calibrated (switched off during the calibration)
        cameras.append(read_vicon_camera(element, f"{path}: camera {name!r}", image_size))
    if not seen:
        raise InputError(f"{path}: no <Camera> elements (not a Vicon calibration?)")
    if not cameras:
        raise InputError(f"{path}: no calibrated {'video ' if video_only else ''}cameras "
                         "(video cameras have SYSTEM=\"DV\"; video_only=False reads the others)")
    try:
        return CameraRig(sorted(cameras, key=lambda c: natural_order(c.name)))
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
