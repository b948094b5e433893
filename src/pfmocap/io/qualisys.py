"""Qualisys QTM calibrations (``.qca.txt``, XML), read into a :class:`CameraRig`.

Per ``<camera>``: ``serial`` (the camera's name here, as in Pose2Sim's converter: the demo's
``cam01`` … matches its videos ``cam01.mp4`` …), ``model``, ``viewrotation``; ``fov_video``
(left, top, right, bottom: the image is ``right - left + 1`` × ``bottom - top + 1`` pixels);
``transform`` (r11 … r33 row by row, and the camera centre x, y, z in mm); ``intrinsic``
(focalLengthU/V and centerPointU/V in sub-pixels, 64 to a pixel; radialDistortion1-3,
tangentalDistortion1-2).

The rows of the transform's matrix are the camera's axes in the world with the camera looking
along its -z and y up the image (OpenGL's axes), so OpenCV's rotation is diag(1, -1, -1) · R
(Pose2Sim's "rotate by π about x") and t = -R · centre. The distortion coefficients are
OpenCV's k1, k2, p1, p2, k3 of normalised coordinates, taken as they are: a board calibration
of the demo's cameras gives coefficients of the file's size (k1 ≈ -0.03 … -0.07, k2 ≈ 0.05 …
0.24 against -0.047, 0.137), not 64 times smaller as Pose2Sim's converter writes them
(``pose2sim_distortion=True`` reproduces its numbers).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.io.calibration_fields import checked_camera, finite_field, natural_order

SUBPIXELS = 64.0  # QTM's sub-pixel units per pixel
OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0])  # camera looking along -z, y up → +z, y down
VIDEO_MODELS = ("video", "hybrid", "none")  # Pose2Sim's video cameras (Miqus Video, …)


def parse_xml(path: Path, kind: str) -> ElementTree.Element:
    """The root element of an XML calibration file, or an InputError naming the file."""
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a {kind} file")
    try:
        return ElementTree.parse(path).getroot()
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except OSError as error:
        raise InputError(f"{path}: cannot be read ({error.strerror or error})") from None
    except (LookupError, ValueError) as error:  # an unknown or damaged declared encoding
        raise InputError(f"{path}: not a readable {kind} file ({error})") from None
    except ElementTree.ParseError as error:
        raise InputError(f"{path}: not valid XML ({error})") from None


def attributes(element: ElementTree.Element | None, keys: tuple[str, ...], where: str,
               tag: str) -> np.ndarray:
    """The numeric attributes ``keys`` of ``element`` as finite floats."""
    if element is None:
        raise InputError(f"{where}: missing the <{tag}> element")
    missing = [k for k in keys if k not in element.attrib]
    if missing:
        raise InputError(f"{where}: <{tag}> lacks {', '.join(missing)}")
    values = []
    for key in keys:
        try:
            values.append(float(element.attrib[key]))
        except ValueError:
            raise InputError(f"{where}: <{tag}> {key}={element.attrib[key]!r} is not a "
                             "number") from None
    return finite_field(values, where, f"<{tag}> {', '.join(keys)}")


def read_qualisys_camera(element: ElementTree.Element, where: str, binning_factor: int = 1,
                         pose2sim_distortion: bool = False) -> Camera:
    """One ``<camera>`` element of a ``.qca.txt`` calibration."""
    name = element.get("serial")
    rotation = element.get("viewrotation", "0").strip()
    if rotation not in ("0", "0.0", ""):
        raise InputError(f"{where}: viewrotation={rotation!r}: calibrations of cameras whose "
                         "view QTM rotates are not supported (rotate the calibration in QTM)")
    left, top, right, bottom = attributes(element.find("fov_video"),
                                          ("left", "top", "right", "bottom"), where, "fov_video")
    b = float(binning_factor)
    width, height = (right - left + 1) / b, (bottom - top + 1) / b
    intrinsic = element.find("intrinsic")
    fu, fv, cu, cv = attributes(intrinsic, ("focalLengthU", "focalLengthV", "centerPointU",
                                            "centerPointV"), where, "intrinsic") / SUBPIXELS
    skew = float(attributes(intrinsic, ("skew",), where, "intrinsic")[0]) / SUBPIXELS \
        if intrinsic is not None and "skew" in intrinsic.attrib else 0.0
    K = np.array([[fu / b, skew / b, (cu - left) / b], [0.0, fv / b, (cv - top) / b],
                  [0.0, 0.0, 1.0]])
    radial = [k for k in ("radialDistortion1", "radialDistortion2", "radialDistortion3")
              if intrinsic is not None and k in intrinsic.attrib]
    k = dict(zip(radial, attributes(intrinsic, tuple(radial), where, "intrinsic"), strict=True))
    p1, p2 = attributes(intrinsic, ("tangentalDistortion1", "tangentalDistortion2"), where,
                        "intrinsic")
    k1, k2, k3 = (k.get(f"radialDistortion{i}", 0.0) for i in (1, 2, 3))
    if pose2sim_distortion:
        distortion = np.array([k1, k2, p1, p2]) / SUBPIXELS / b
    else:
        distortion = np.array([k1, k2, p1, p2, k3])
    transform = element.find("transform")
    matrix = attributes(transform, tuple(f"r{i}{j}" for i in "123" for j in "123"), where,
                        "transform").reshape(3, 3)
    centre = attributes(transform, ("x", "y", "z"), where, "transform") / 1000.0
    R = OPENGL_TO_OPENCV @ matrix
    return checked_camera(where, name, size=(int(round(width)), int(round(height))), K=K,
                          distortion=distortion, R=R, t=-R @ centre)


def read_qualisys(path: str | os.PathLike, binning_factor: int = 1,
                  pose2sim_distortion: bool = False) -> CameraRig:
    """The video cameras of a Qualisys QTM ``.qca.txt`` calibration, named by serial, in
    natural order (metres, OpenCV's camera axes).

    ``binning_factor``: 2 when the videos were filmed binned (540p from a 1080p sensor).
    ``pose2sim_distortion``: divide the distortion coefficients by 64 (and the binning factor)
    and drop k3, as Pose2Sim's converter does.
    """
    path = Path(path)
    if int(binning_factor) != binning_factor or binning_factor < 1:
        raise InputError(f"binning_factor must be a positive integer, got {binning_factor!r}")
    root = parse_xml(path, "Qualisys .qca.txt")
    elements = root.findall(".//cameras/camera")
    if not elements:
        raise InputError(f"{path}: no <cameras><camera> elements (not a Qualisys calibration?)")
    cameras = []
    for index, element in enumerate(elements):
        name = element.get("serial")
        if not name:
            raise InputError(f"{path}: camera {index + 1} has no serial")
        model = element.get("model", "none").lower()
        if not any(kind in model for kind in VIDEO_MODELS):
            continue  # a marker camera: no video to track people in
        cameras.append(read_qualisys_camera(element, f"{path}: camera {name!r}", binning_factor,
                                            pose2sim_distortion))
    if not cameras:
        raise InputError(f"{path}: no video cameras (models: "
                         f"{sorted({e.get('model', '') for e in elements})})")
    try:
        return CameraRig(sorted(cameras, key=lambda c: natural_order(c.name)))
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
