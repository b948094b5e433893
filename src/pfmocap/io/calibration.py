"""Calibration files that users already have, read into a :class:`CameraRig`.

* ``calibration.toml`` in the layout of aniposelib and Pose2Sim: one table per
  camera with ``name``, ``size`` [width, height], ``matrix`` (3×3),
  ``distortions`` (OpenCV's 4, 5 or 8), ``rotation`` (a Rodrigues vector,
  world → camera) and ``translation``; an optional ``[metadata]`` table.
  FreeMoCap writes translations in millimetres: ``unit="auto"`` takes a file
  whose median camera distance from the origin exceeds 50 as millimetres.
* EasyMocap's ``intri.yml`` / ``extri.yml`` (OpenCV FileStorage: ``names``,
  ``K_<name>``, ``dist_<name>``; ``R_<name>`` Rodrigues or ``Rot_<name>``,
  ``T_<name>``, metres).
* PARSEC bodytrack's ``CameraN.cal`` (Bouguet's toolbox: fc, cc, alpha_c, kc,
  R row-major, T in mm, omc): kc = (k1, k2, p1, p2, k3) in OpenCV's order, and
  skew alpha_c·fc₁ in K — the same model exactly.
* Qualisys ``.qca.txt`` (:mod:`pfmocap.io.qualisys`), Vicon ``.xcp`` (:mod:`pfmocap.io.vicon`),
  OpenCap ``.pickle`` (:mod:`pfmocap.io.opencap`), Caliscope ``config.toml`` /
  ``camera_array.toml`` (:mod:`pfmocap.io.caliscope`).

:func:`read_calibration` tells them apart by what the path is; :func:`convert_calibration`
writes any of them as ``calibration.toml``.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from pathlib import Path

import numpy as np
import yaml

from pfmocap.errors import InputError
from pfmocap.files import atomic_output
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.io.calibration_fields import (
    array_field,
    checked_camera,
    matrix_to_rodrigues,
    rodrigues_to_matrix,
)

MILLIMETRE_DISTANCE = 50.0  # a median camera distance above this (in file units) means mm


# calibration.toml --------------------------------------------------------------------------
def read_calibration_toml(path: str | os.PathLike, unit: str = "auto") -> CameraRig:
    """The cameras of an aniposelib / Pose2Sim / FreeMoCap ``calibration.toml``.

    ``unit``: "m", "mm", or "auto" (millimetres when the cameras' median distance from
    the origin is over 50 file units).
    """
    path = Path(path)
    if unit not in ("m", "mm", "auto"):
        raise InputError(f"unit must be 'm', 'mm' or 'auto', got {unit!r}")
    try:
        with path.open("rb") as stream:
            document = tomllib.load(stream)
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: not valid TOML ({error})") from None
    except OSError as error:
        raise InputError(f"{path}: cannot read the calibration ({error.strerror})") from None
    tables = {key: value for key, value in document.items()
              if isinstance(value, dict) and key != "metadata"}
    if not tables:
        raise InputError(f"{path}: no camera tables (expected [cam_0], [cam_1], …)")
    raw = []
    for key, table in tables.items():
        name = str(table.get("name", key))
        where = f"{path}: camera {name!r}"
        missing = [k for k in ("size", "matrix", "rotation", "translation") if k not in table]
        if missing:
            raise InputError(f"{where}: missing {', '.join(missing)}")
        if table.get("fisheye", False):
            raise InputError(f"{where}: fisheye calibrations are not supported")
        size = array_field(table["size"], (2,), where, "size")
        raw.append((name, where, size, array_field(table["matrix"], (3, 3), where, "matrix"),
                    _distortions(table.get("distortions", [0.0] * 5), where),
                    array_field(table["rotation"], (3,), where, "rotation"),
                    array_field(table["translation"], (3,), where, "translation")))
    scale = 1.0
    if unit == "mm":
        scale = 1e-3
    elif unit == "auto":
        distances = [np.linalg.norm(rodrigues_to_matrix(r).T @ t) for *_, r, t in raw]
        scale = 1e-3 if np.median(distances) > MILLIMETRE_DISTANCE else 1.0
    return CameraRig([checked_camera(where, name, size=(int(size[0]), int(size[1])), K=K,
                                     distortion=dist, R=rodrigues_to_matrix(r), t=t * scale)
                      for name, where, size, K, dist, r, t in raw])


def _distortions(value, where: str) -> np.ndarray:
    """A camera's 4, 5 or 8 distortion coefficients, checked (numbers, finite)."""
    count = np.size(value) if isinstance(value, list | tuple) else 0
    if count not in (4, 5, 8):
        raise InputError(f"{where}: distortions must be a list of 4, 5 or 8 numbers, got "
                         f"{value!r:.60}")
    return array_field(value, (count,), where, "distortions")


def write_calibration_toml(rig: CameraRig, path: str | os.PathLike,
                           metadata: dict | None = None) -> Path:
    """Write a rig as ``calibration.toml`` (aniposelib / Pose2Sim layout, metres), atomically."""
    import tomli_w

    document = {}
    for index, camera in enumerate(rig):
        document[f"cam_{index}"] = {
            "name": camera.name, "size": [int(v) for v in camera.size],
            "matrix": camera.K.tolist(),
            "distortions": camera.distortion[:5].tolist() if not camera.distortion[5:].any()
            else camera.distortion.tolist(),
            "rotation": matrix_to_rodrigues(camera.R).tolist(),
            "translation": camera.t.tolist(), "fisheye": False,
        }
    document["metadata"] = {"adjusted": False, "error": 0.0, **(metadata or {})}
    path = Path(path)
    with atomic_output(path) as temporary, open(temporary, "wb") as stream:
        tomli_w.dump(document, stream)
    return path


# EasyMocap ---------------------------------------------------------------------------------
class _OpenCvYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader, reading OpenCV FileStorage's ``!!opencv-matrix`` as arrays."""


def _opencv_matrix(loader: yaml.SafeLoader, node: yaml.Node) -> np.ndarray:
    fields = loader.construct_mapping(node, deep=True)
    rows, cols, data = fields.get("rows"), fields.get("cols"), fields.get("data")
    if not (isinstance(rows, int) and isinstance(cols, int) and isinstance(data, list)
            and rows >= 0 and cols >= 0 and len(data) == rows * cols):
        raise yaml.constructor.ConstructorError(
            None, None, f"an opencv-matrix of {rows!r} × {cols!r} with "
            f"{len(data) if isinstance(data, list) else 'no'} values", node.start_mark)
    return np.asarray(data, dtype=float).reshape(rows, cols)


_OpenCvYamlLoader.add_constructor("tag:yaml.org,2002:opencv-matrix", _opencv_matrix)


def _opencv_yaml(path: Path) -> dict:
    """An OpenCV FileStorage YAML file, as EasyMocap writes them, read by PyYAML (OpenCV's
    own reader aborts the process on some damaged files)."""
    if not path.is_file():
        raise InputError(f"{path}: no such calibration file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: cannot read it ({error!s:.100})") from None
    if text.startswith("%YAML:"):  # OpenCV's directive, not YAML's
        text = text.partition("\n")[2]
    try:
        document = yaml.load(text, Loader=_OpenCvYamlLoader)  # a safe loader
    except (yaml.YAMLError, RecursionError) as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else "damaged"
        raise InputError(f"{path}: not an OpenCV YAML file ({reason})") from None
    if not isinstance(document, dict):
        raise InputError(f"{path}: not an OpenCV YAML file of named values")
    return document


def _names(document: dict, path: Path) -> list[str]:
    names = document.get("names")
    if not isinstance(names, list) or not names or not all(
            isinstance(n, str | int) and not isinstance(n, bool) for n in names):
        raise InputError(f"{path}: missing the list 'names' (camera names)")
    return [str(n) for n in names]


def _matrix(document: dict, key: str, shape: tuple[int, ...], where: str) -> np.ndarray:
    if key not in document:
        raise InputError(f"{where}: missing {key}")
    if not isinstance(document[key], np.ndarray):
        raise InputError(f"{where}: {key} must be an opencv-matrix, got {document[key]!r:.60}")
    return array_field(document[key], shape, where, key)


def _whole(document: dict, key: str, where: str) -> int | None:
    value = document.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            value) or value != int(value) or not 0 < value < 1e6:
        raise InputError(f"{where}: {key} must be a whole number of pixels, got {value!r:.60}")
    return int(value)


def read_easymocap(intri: str | os.PathLike, extri: str | os.PathLike | None = None,
                   image_size: tuple[int, int] | None = None) -> CameraRig:
    """The cameras of EasyMocap's ``intri.yml`` and ``extri.yml`` (``extri`` defaults to the
    file beside ``intri``). Image sizes come from ``H_<name>`` / ``W_<name>`` where present,
    else ``image_size``, else twice the principal point (as Pose2Sim's converter does)."""
    intri = Path(intri)
    if intri.is_dir():
        intri = intri / "intri.yml"
    extri = intri.with_name("extri.yml") if extri is None else Path(extri)
    try:
        return _read_easymocap(intri, extri, image_size)
    except (ValueError, TypeError, OverflowError) as error:
        reason = str(error).strip().splitlines()[-1] if str(error).strip() else type(
            error).__name__
        raise InputError(f"{intri} and {extri.name}: not a readable EasyMocap calibration "
                         f"({reason})") from None


def _read_easymocap(intri: Path, extri: Path, image_size) -> CameraRig:
    intrinsics, extrinsics = _opencv_yaml(intri), _opencv_yaml(extri)
    cameras = []
    for name in _names(intrinsics, intri):
        where_in, where_ex = f"{intri}: camera {name!r}", f"{extri}: camera {name!r}"
        K = _matrix(intrinsics, f"K_{name}", (3, 3), where_in)
        dist = intrinsics.get(f"dist_{name}")
        if dist is not None and not isinstance(dist, np.ndarray):
            raise InputError(f"{where_in}: dist_{name} must be an opencv-matrix")
        dist = np.zeros(5) if dist is None else _distortions(dist.reshape(-1).tolist(), where_in)
        if f"Rot_{name}" in extrinsics:
            R = _matrix(extrinsics, f"Rot_{name}", (3, 3), where_ex)
        else:
            R = rodrigues_to_matrix(_matrix(extrinsics, f"R_{name}", (3,), where_ex))
        t = _matrix(extrinsics, f"T_{name}", (3,), where_ex)
        height = _whole(intrinsics, f"H_{name}", where_in)
        width = _whole(intrinsics, f"W_{name}", where_in)
        if height is not None and width is not None:
            size = (width, height)
        elif image_size is not None:
            size = tuple(int(v) for v in image_size)
        else:
            size = (int(round(2 * K[0, 2])), int(round(2 * K[1, 2])))
        cameras.append(checked_camera(f"{intri} and {extri.name}", name, size=size, K=K,
                                      distortion=dist, R=R, t=t))
    return CameraRig(cameras)


# PARSEC bodytrack --------------------------------------------------------------------------
BODYTRACK_IMAGE_SIZE = (640, 480)


def read_bodytrack_camera(path: str | os.PathLike, name: str | None = None,
                          image_size: tuple[int, int] = BODYTRACK_IMAGE_SIZE) -> Camera:
    """One ``CameraN.cal`` (25 numbers: fc, cc, alpha_c, kc, R, T in mm, omc)."""
    path = Path(path)
    name = name or path.stem
    try:
        values = np.array(path.read_text().split(), dtype=np.float64)
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or "not a text file"
        raise InputError(f"{path}: cannot read it ({reason})") from None
    except ValueError:
        raise InputError(f"{path}: camera {name!r}: not all values are numbers") from None
    if values.size != 25:
        raise InputError(f"{path}: camera {name!r}: expected 25 numbers (fc, cc, alpha_c, kc, "
                         f"R, T, omc), got {values.size}")
    fc, cc, alpha, kc = values[0:2], values[2:4], values[4], values[5:10]
    K = np.array([[fc[0], alpha * fc[0], cc[0]], [0.0, fc[1], cc[1]], [0.0, 0.0, 1.0]])
    return checked_camera(f"{path}", name, size=image_size, K=K, distortion=kc,
                          R=values[10:19].reshape(3, 3), t=values[19:22] / 1000.0)


def read_bodytrack_calibration(folder: str | os.PathLike) -> CameraRig:
    """Every ``CameraN.cal`` of a bodytrack ``CALIB/`` folder, named ``CAMN`` in N order."""
    folder = Path(folder)
    files = sorted(folder.glob("Camera*.cal"),
                   key=lambda p: int(re.sub(r"\D", "", p.stem) or 0))
    if not files:
        raise InputError(f"{folder}: no Camera*.cal files")
    return CameraRig([read_bodytrack_camera(f, "CAM" + re.sub(r"\D", "", f.stem))
                      for f in files])


def _is_toml_caliscope(path: Path) -> tuple[bool, dict | None]:
    from pfmocap.io.caliscope import caliscope_tables

    try:
        with path.open("rb") as stream:
            document = tomllib.load(stream)
    except (OSError, tomllib.TOMLDecodeError):
        return False, None  # read_calibration_toml says what is wrong
    return caliscope_tables(document) is not None, document


def read_calibration(path: str | os.PathLike) -> CameraRig:
    """Any supported calibration, by what ``path`` is: an aniposelib / Pose2Sim / FreeMoCap
    ``.toml``, a Caliscope ``config.toml`` or ``camera_array.toml`` (told apart by their
    tables), a Qualisys ``.qca.txt``, a Vicon ``.xcp``, an OpenCap ``.pickle``, EasyMocap's
    ``intri.yml``, a bodytrack ``.cal``, or a folder holding one of them (OpenCap and bodytrack:
    one file per camera)."""
    from pfmocap.io.caliscope import read_caliscope
    from pfmocap.io.opencap import OPENCAP_FILE, read_opencap
    from pfmocap.io.qualisys import read_qualisys
    from pfmocap.io.vicon import read_vicon

    path = Path(path)
    name = path.name.lower()
    if not path.exists():
        raise InputError(f"{path}: not a calibration this reads: no such file or folder")
    if path.is_file():
        if path.suffix == ".toml":
            caliscope, document = _is_toml_caliscope(path)
            return read_caliscope(path, document) if caliscope else read_calibration_toml(path)
        if name.endswith((".qca.txt", ".qca")):
            return read_qualisys(path)
        if path.suffix.lower() == ".xcp":
            return read_vicon(path)
        if path.suffix.lower() in (".pickle", ".pkl"):
            return read_opencap(path)
        if path.suffix == ".cal":
            return CameraRig([read_bodytrack_camera(path)])
        if path.name == "intri.yml":
            return read_easymocap(path)
    elif path.is_dir():
        if (path / "intri.yml").is_file():
            return read_easymocap(path)
        if any(path.glob("Camera*.cal")):
            return read_bodytrack_calibration(path)
        if (path / "calibration.toml").is_file():
            return read_calibration_toml(path / "calibration.toml")
        for candidate in ("camera_array.toml", "config.toml"):
            if (path / candidate).is_file() and _is_toml_caliscope(path / candidate)[0]:
                return read_caliscope(path / candidate)
        for pattern, reader in (("*.qca.txt", read_qualisys), ("*.xcp", read_vicon)):
            found = sorted(path.glob(pattern))
            if len(found) > 1:
                raise InputError(f"{path}: {len(found)} {pattern} files; name the one to read")
            if found:
                return reader(found[0])
        if any(path.glob("*.pickle")) or any(path.glob(f"*/{OPENCAP_FILE}")):
            return read_opencap(path)
    raise InputError(f"{path}: not a calibration this reads (calibration.toml, Caliscope "
                     "config.toml, .qca.txt, .xcp, OpenCap .pickle, intri.yml + extri.yml, or "
                     "bodytrack Camera*.cal)")


def convert_calibration(source: str | os.PathLike, out: str | os.PathLike) -> Path:
    """Read any supported calibration and write it as an aniposelib / Pose2Sim
    ``calibration.toml`` (metres, world → camera), atomically; the path written."""
    rig = read_calibration(source)
    return write_calibration_toml(rig, out, metadata={"converted_from": Path(source).name})
