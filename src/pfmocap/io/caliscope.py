"""Caliscope calibrations, read into a :class:`CameraRig`.

Caliscope keeps its cameras in the session's ``config.toml`` as ``[cam_0]`` … tables (``port``)
or, in later versions, in ``camera_array.toml`` as ``[cameras.0]`` … (``cam_id``); each has
``size`` [width, height], ``matrix`` (3×3), ``distortions`` (OpenCV's 5), ``rotation`` (world →
camera: a 3×3 matrix, or a Rodrigues vector) and ``translation`` (metres). Cameras marked
``ignore = true`` are left out; they are named ``cam_<port>``.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.camera import CameraRig
from pfmocap.io.calibration_fields import (
    array_field,
    checked_camera,
    finite_field,
    rodrigues_to_matrix,
)


def caliscope_tables(document: dict) -> dict[str, dict] | None:
    """The camera tables of a Caliscope TOML document by port, or None if it is not one."""
    cameras = document.get("cameras")
    if isinstance(cameras, dict) and cameras and all(isinstance(v, dict)
                                                     for v in cameras.values()):
        return {str(table.get("cam_id", key)): table for key, table in cameras.items()}
    tables = {key: value for key, value in document.items()
              if isinstance(value, dict) and key.startswith("cam_")}
    if tables and all("port" in t and "name" not in t for t in tables.values()):
        return {str(table["port"]): table for table in tables.values()}
    return None


def _load(path: Path) -> dict:
    if path.is_dir():
        for candidate in ("camera_array.toml", "config.toml"):
            if (path / candidate).is_file():
                return _load(path / candidate)
        raise InputError(f"{path}: no Caliscope camera_array.toml or config.toml")
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except OSError as error:
        raise InputError(f"{path}: cannot be read ({error.strerror or error})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: not valid TOML ({error})") from None


def read_caliscope(path: str | os.PathLike, document: dict | None = None) -> CameraRig:
    """The calibrated cameras of a Caliscope ``config.toml`` / ``camera_array.toml`` (or its
    session folder), in port order."""
    path = Path(path)
    if path.is_dir():
        path = next((path / n for n in ("camera_array.toml", "config.toml")
                     if (path / n).is_file()), path)
    document = _load(path) if document is None else document
    tables = caliscope_tables(document)
    if tables is None:
        raise InputError(f"{path}: no Caliscope camera tables ([cam_0] with port = 0, or "
                         "[cameras.0])")
    cameras = []
    for port, table in sorted(tables.items(), key=lambda item: (len(item[0]), item[0])):
        if table.get("ignore", False):
            continue
        name = f"cam_{port}"
        where = f"{path}: camera {name!r}"
        missing = [k for k in ("size", "matrix", "rotation", "translation") if k not in table]
        if missing:
            raise InputError(f"{where}: missing {', '.join(missing)} (not calibrated yet?)")
        size = array_field(table["size"], (2,), where, "size")
        rotation = finite_field(table["rotation"], where, "rotation")
        if rotation.size == 3:
            R = rodrigues_to_matrix(rotation.reshape(3))
        else:
            R = array_field(rotation, (3, 3), where, "rotation")
        distortion = finite_field(table.get("distortions", np.zeros(5)), where, "distortions")
        cameras.append(checked_camera(
            where, name, size=(int(size[0]), int(size[1])),
            K=array_field(table["matrix"], (3, 3), where, "matrix"),
            distortion=distortion.reshape(-1), R=R,
            t=array_field(table["translation"], (3,), where, "translation")))
    if not cameras:
        raise InputError(f"{path}: every camera is ignored")
    return CameraRig(cameras)
