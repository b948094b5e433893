"""The checked fields that every calibration reader builds its cameras from.

Each reader (:mod:`pfmocap.io.calibration` and the formats' modules beside it) turns what
it read into arrays and cameras through these, so that a bad value is reported with the
file and the key it came from.
"""

from __future__ import annotations

import re

import cv2
import numpy as np

from pfmocap.errors import InputError, PfmocapError
from pfmocap.geometry.camera import Camera


def finite_field(value, where: str, key: str) -> np.ndarray:
    """``value`` as a float64 array, or an InputError if it is not numeric or not finite."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{where}: {key} is not numeric ({error})") from None
    if not np.all(np.isfinite(array)):
        raise InputError(f"{where}: {key} has values that are not finite: {array.tolist()}")
    return array


def array_field(value, shape: tuple[int, ...], where: str, key: str) -> np.ndarray:
    """``value`` as a finite float64 array of ``shape``, or an InputError naming ``key``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{where}: {key} is not numeric ({error})") from None
    if array.size != int(np.prod(shape)) or (len(shape) > 1 and array.shape != shape):
        raise InputError(f"{where}: {key} must have shape {shape}, got {array.shape}")
    return finite_field(array, where, key).reshape(shape)


def checked_camera(where: str, name: str, **fields) -> Camera:
    """A :class:`Camera`, or an InputError that names ``where`` it was read from."""
    try:
        return Camera(name, **fields)
    except PfmocapError as error:
        raise InputError(f"{where}: {error}") from None


def rodrigues_to_matrix(vector: np.ndarray) -> np.ndarray:
    """A rotation matrix from a Rodrigues (axis × angle) vector, as OpenCV's."""
    matrix, _ = cv2.Rodrigues(np.asarray(vector, dtype=np.float64).reshape(3, 1))
    return matrix


def matrix_to_rodrigues(matrix: np.ndarray) -> np.ndarray:
    """The Rodrigues (axis × angle) vector (3,) of a rotation matrix, as OpenCV's."""
    vector, _ = cv2.Rodrigues(np.asarray(matrix, dtype=np.float64))
    return vector.reshape(3)


def natural_order(name: str) -> list:
    """A sort key that puts "cam2" before "cam10"."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]
