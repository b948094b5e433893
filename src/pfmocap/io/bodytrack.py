"""Files of the PARSEC bodytrack benchmark: pose limits and poses (its body shape file is
the primitive model's own: :func:`pfmocap.body.primitive.read_body_shape`).

Formats (see ``../shared/data/README.md``): ``PoseParameters.txt`` 31 noise σ, 31
minima, 31 maxima;
``InitialPose.txt`` and ``poses.txt`` one pose of 31 values per line (angles
in radians, translation in millimetres).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.files import read_number_rows

N_POSE_VALUES = 31


@dataclass(frozen=True)
class BodytrackPoseParameters:
    """Per-DOF annealing noise σ and limits, in the file's order and units."""

    sigma: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def read_pose_parameters(path: str | os.PathLike) -> BodytrackPoseParameters:
    """Read ``PoseParameters.txt``: 31 σ, 31 minima, 31 maxima."""
    path, rows = read_number_rows(path, "bodytrack pose parameters")
    values = np.array([v for row in rows for v in row])
    if values.size != 3 * N_POSE_VALUES:
        raise InputError(f"{path}: expected 93 numbers (31 σ, 31 minima, 31 maxima), "
                         f"found {values.size}")
    sigma, lower, upper = values.reshape(3, N_POSE_VALUES)
    return BodytrackPoseParameters(sigma=sigma, lower=lower, upper=upper)


def read_pose_values(path: str | os.PathLike) -> np.ndarray:
    """``InitialPose.txt`` or a ``poses.txt`` as written: (T, 31), one pose per non-empty
    line, in bodytrack's order and units (radians, millimetres)."""
    path, rows = read_number_rows(path, "bodytrack pose")
    poses = [row for row in rows if row]
    for number, row in enumerate(poses, 1):
        if len(row) != N_POSE_VALUES:
            raise InputError(f"{path}: pose {number} has {len(row)} values, expected 31")
    if not poses:
        raise InputError(f"{path}: no pose in the file")
    return np.array(poses)


def read_poses(path: str | os.PathLike) -> np.ndarray:
    """``InitialPose.txt`` or a ``poses.txt`` as states (T, 31) of
    :func:`pfmocap.body.skeletons.bodytrack`, in pfmocap's units (metres, radians)."""
    from pfmocap.body.skeletons import from_bodytrack_pose

    return from_bodytrack_pose(read_pose_values(path))


def write_poses(path: str | os.PathLike, states: np.ndarray) -> Path:
    """Write states (T, 31) of the bodytrack skeleton as a ``poses.txt`` in bodytrack's own
    order and units, one pose a line, atomically."""
    from pfmocap.body.skeletons import to_bodytrack_pose
    from pfmocap.files import atomic_output

    states = np.atleast_2d(np.asarray(states, dtype=np.float64))
    if states.ndim != 2 or states.shape[1] != N_POSE_VALUES:
        raise InputError(f"bodytrack poses have 31 values each, got shape {states.shape}")
    path = Path(path)
    with atomic_output(path) as temporary:
        np.savetxt(temporary, to_bodytrack_pose(states), fmt="%.10g")
    return path
