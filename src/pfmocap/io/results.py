"""Result folders of ``pfmocap track``.

```
result/
  tracking.npz     frames, states, best, joints (T, J, 3), log_likelihood, ess,
                   spread_mm (T, J), recoveries, shape, joint_names, model; smoothed
                   runs (``pfmocap track --smooth``) also filtered_states and
                   filtered_joints, the tracker's own before smoothing
  settings.json    the tracker's settings, the session, the subject, timings
```

The folder is written as ``result.partial/`` and renamed when complete; while
``pfmocap track`` runs, that folder also holds its checkpoint (every 10 frames),
from which a run interrupted and started again with the same arguments carries on.
"""

from __future__ import annotations

import json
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
    extra = {} if result.filtered_states is None else {
        "filtered_states": result.filtered_states, "filtered_joints": result.filtered_joints}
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
    """Open a result folder."""
    path = Path(path)
    if not (path / "tracking.npz").is_file():
        raise InputError(f"{path}: not a result folder (no tracking.npz)")
    arrays = read_npz(path / "tracking.npz", "tracking result")
    settings_file = path / "settings.json"
    settings = json.loads(settings_file.read_text()) if settings_file.is_file() else {}
    return SavedResult(path, arrays, settings)
