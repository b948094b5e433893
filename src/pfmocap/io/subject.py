"""``subject.json``: the initialised subject — body model, shape, measurements, the first
frame's state and the states found on every frame used.

    {"model": "pca", "shape": [...], "measurements": {"height": 1.74, ...},
     "initial_state": [...], "frame_states": {"0": [...], ...}, "seconds": 41.2}

Read back, every value is checked (types, lengths, finiteness: JSON as Python writes it
allows NaN and Infinity), so a damaged file is an :class:`~pfmocap.errors.InputError`
naming the key, not a track of NaN joints.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.files import atomic_output
from pfmocap.tracking.init import InitialisationResult

REQUIRED = ("model", "shape", "measurements", "initial_state")


def write_subject(result: InitialisationResult, path: str | os.PathLike) -> Path:
    """Write ``subject.json`` atomically."""
    path = Path(path)
    with atomic_output(path) as temporary:
        temporary.write_text(json.dumps(result.to_json(), indent=2))
    return path


def read_subject(path: str | os.PathLike) -> InitialisationResult:
    """Read and check a ``subject.json`` (see the module's docstring)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such subject file") from None
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or "not a text file"
        raise InputError(f"{path}: cannot read the subject file ({reason})") from None
    except (json.JSONDecodeError, RecursionError) as error:
        raise InputError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: a subject file holds a JSON object, not "
                         f"{type(data).__name__}")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise InputError(f"{path}: missing {', '.join(missing)}")
    if not isinstance(data["model"], str):
        raise InputError(f"{path}: model must be a name, got {data['model']!r}")
    shape = _numbers(path, "shape", data["shape"])
    initial = _numbers(path, "initial_state", data["initial_state"])
    measurements = data["measurements"]
    if not isinstance(measurements, dict):
        raise InputError(f"{path}: measurements must be an object of numbers")
    for key, value in measurements.items():
        _number(path, f"measurements.{key}", value)
    frame_states = data.get("frame_states", {})
    if not isinstance(frame_states, dict):
        raise InputError(f"{path}: frame_states must be an object, frame → state")
    states = {}
    for key, value in frame_states.items():
        if not str(key).isdigit():
            raise InputError(f"{path}: frame_states has {key!r}, not a frame number")
        states[int(key)] = _numbers(path, f"frame_states.{key}", value, len(initial))
    seconds = _number(path, "seconds", data.get("seconds", 0.0))
    return InitialisationResult(data["model"], shape, measurements, initial, states, seconds)


def _number(path: Path, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            value):
        raise InputError(f"{path}: {key} must be a finite number, got {value!r}")
    return float(value)


def _numbers(path: Path, key: str, value, length: int | None = None) -> np.ndarray:
    """A non-empty list of finite numbers (of ``length``, if given)."""
    if not isinstance(value, list) or not value:
        raise InputError(f"{path}: {key} must be a list of numbers, got {value!r:.60}")
    out = np.array([_number(path, f"{key}[{i}]", v) for i, v in enumerate(value)])
    if length is not None and len(out) != length:
        raise InputError(f"{path}: {key} has {len(out)} values, initial_state {length}")
    return out
