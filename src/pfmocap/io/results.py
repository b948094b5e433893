"""Result folders of ``pfmocap track``.

```
result/
  tracking.npz     frames, states, best, joints (T, J, 3), log_likelihood, ess,
                   spread_mm (T, J), recoveries, shape, joint_names, model; smoothed
                   runs (``pfmocap track --smooth``) also filtered_states and
                   filtered_joints, the tracker's own before smoothing; from
                   ``pfmocap track``, cameras_seen (T, C: which had a picture) and
                   camera_iou (T, C: each mask against the tracked silhouette)
  settings.json    the tracker's settings, the session, the subject, timings, and
                   camera_notes (dropped frames, cameras the others disagree with)
```

The folder is written as ``result.partial/`` and renamed when complete; while
``pfmocap track`` runs, that folder also holds its checkpoint (every 10 frames),
from which a run interrupted and started again with the same arguments carries on.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.files import check_replaceable, read_npz, write_npz

#: what marks a result folder pfmocap wrote (``--overwrite`` replaces nothing else)
RESULT_MARKS = ("tracking.npz",)

ARRAYS = ("frames", "states", "best", "joints", "log_likelihood", "ess", "spread_mm")


@dataclass
class SavedResult:
    path: Path
    arrays: dict
    settings: dict

    @property
    def joints(self) -> np.ndarray:
        return self.arrays["joints"]

    @property
    def joint_names(self) -> list[str]:
        return [str(n) for n in self.arrays["joint_names"]]


def write_result(path: str | os.PathLike, result, shape: np.ndarray, joint_names: list[str],
                 model: str, settings: dict, overwrite: bool = False) -> Path:
    """Write a :class:`pfmocap.tracking.TrackResult` as a result folder."""
    path = check_replaceable(path, "result", RESULT_MARKS, overwrite)
    partial = path.with_name(path.name + ".partial")
    partial.mkdir(parents=True, exist_ok=True)
    extra = dict(result.extra)  # what other collectors kept (camera_iou, cameras_seen…)
    if result.filtered_states is not None:
        extra.update(filtered_states=result.filtered_states,
                     filtered_joints=result.filtered_joints)
    write_npz(partial / "tracking.npz", **{k: getattr(result, k) for k in ARRAYS}, **extra,
              recoveries=np.array(result.recoveries, dtype=np.int64), shape=np.asarray(shape),
              joint_names=np.array(joint_names), model=np.array(model))
    (partial / "settings.json").write_text(json.dumps(settings, indent=2, default=str))
    # a finished run needs no checkpoint: removed once the result is whole (on a full disk
    # the write above fails first, and the checkpoint is kept to resume from)
    for leftover in ("checkpoint.npz", "checkpoint.damaged.npz", "run.json"):
        (partial / leftover).unlink(missing_ok=True)
    if path.exists():
        shutil.rmtree(path)
    partial.rename(path)
    return path


def read_result(path: str | os.PathLike) -> SavedResult:
    """Open a result folder, its arrays and settings checked (:func:`check_result`)."""
    path = Path(path)
    if not (path / "tracking.npz").is_file():
        raise InputError(f"{path}: not a result folder (no tracking.npz)")
    arrays = read_npz(path / "tracking.npz", "tracking result")
    check_result(path / "tracking.npz", arrays)
    settings_file = path / "settings.json"
    settings = {}
    if settings_file.is_file():
        try:
            settings = json.loads(settings_file.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
            raise InputError(f"{settings_file}: not readable settings ({error!s:.120})") \
                from None
        if not isinstance(settings, dict):
            raise InputError(f"{settings_file}: the settings must be a JSON object")
        fps = settings.get("fps")
        if fps is not None and not _positive_number(fps):
            raise InputError(f"{settings_file}: fps must be a positive number, got {fps!r}")
        notes = settings.get("camera_notes")
        if notes is not None and not (isinstance(notes, list)
                                      and all(isinstance(n, str) for n in notes)):
            raise InputError(f"{settings_file}: camera_notes must be a list of text")
    return SavedResult(path, arrays, settings)


def _positive_number(value) -> bool:
    """Whether a JSON value is a finite number above 0 (not a bool, not a huge integer)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(float(value)) and value > 0
    except OverflowError:
        return False


def check_result(where: Path, arrays: dict) -> None:
    """Every array a result needs, of its shape and kind: T frames of D-value states and
    J joints, finite where they are numbers (an InputError naming the array otherwise)."""
    missing = [k for k in (*ARRAYS, "joint_names", "shape", "model") if k not in arrays]
    if missing:
        raise InputError(f"{where}: missing {', '.join(missing)}")
    states, joints = arrays["states"], arrays["joints"]
    if states.ndim != 2 or joints.ndim != 3 or joints.shape[2] != 3:
        raise InputError(f"{where}: states must be (T, D) and joints (T, J, 3), got "
                         f"{states.shape} and {joints.shape}")
    n, j = len(states), joints.shape[1]
    expected = {"frames": (n,), "best": states.shape, "joints": (n, j, 3),
                "log_likelihood": (n,), "ess": (n,), "spread_mm": (n, j),
                "joint_names": (j,), "model": ()}
    for key, shape in expected.items():
        if arrays[key].shape != shape:
            raise InputError(f"{where}: {key} must have shape {shape}, got "
                             f"{arrays[key].shape}")
    for key in ("frames", "states", "best", "joints", "shape"):
        if not np.issubdtype(arrays[key].dtype, np.number) or not np.all(
                np.isfinite(arrays[key])):
            raise InputError(f"{where}: {key} must be finite numbers")
    if arrays["joint_names"].dtype.kind != "U" or arrays["model"].dtype.kind != "U":
        raise InputError(f"{where}: joint_names and model must be text")
    seen, iou = arrays.get("cameras_seen"), arrays.get("camera_iou")
    if seen is not None and (seen.dtype != bool or seen.ndim != 2 or len(seen) != n):
        raise InputError(f"{where}: cameras_seen must be (T, C) booleans for the {n} "
                         f"frames, got {seen.dtype} {seen.shape}")
    if iou is not None and (not np.issubdtype(iou.dtype, np.floating) or iou.ndim != 2
                            or len(iou) != n or (seen is not None and iou.shape != seen.shape)):
        raise InputError(f"{where}: camera_iou must be (T, C) numbers for the {n} frames, "
                         f"got {iou.dtype} {iou.shape}")
