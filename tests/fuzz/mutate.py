"""Deterministic mutations of a reader's input: bytes damaged, numbers made absurd, and the
structure of JSON documents and npz archives changed."""

from __future__ import annotations

import io
import json
import re
import zipfile

import numpy as np

#: what a number in a text file becomes
ABSURD_NUMBERS = (b"nan", b"NaN", b"inf", b"-inf", b"1e308", b"-1e308", b"1e-320", b"0",
                  b"-0", b"-1", b"99999999999999999999999", b"1.5", b"", b"x", b"0x10")
NUMBER = re.compile(rb"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")
#: what a JSON value becomes
ABSURD_VALUES = (float("nan"), float("inf"), -1, 0, 1e308, "", "x", None, [], {}, True,
                 [[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]], [1.0] * 3, {"a": 1})


def damaged_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    """One damaged copy of ``data``: bits flipped, a run dropped or repeated, cut short,
    junk inserted, or a number made absurd."""
    out = bytearray(data)
    kind = int(rng.integers(6))
    if not out:
        return bytes(rng.integers(0, 256, 16, dtype=np.uint8))
    if kind == 0:
        for position in rng.integers(0, len(out), 1 + rng.integers(8)):
            out[position] ^= 1 << int(rng.integers(8))
    elif kind == 1:
        start = int(rng.integers(len(out)))
        del out[start:start + int(rng.integers(1, 40))]
    elif kind == 2:
        start = int(rng.integers(len(out)))
        out[start:start] = out[start:start + int(rng.integers(1, 40))] * int(rng.integers(2, 6))
    elif kind == 3:
        out = out[:int(rng.integers(len(out)))]
    elif kind == 4:
        start = int(rng.integers(len(out) + 1))
        out[start:start] = bytes(rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8))
    else:
        return absurd_numbers(bytes(out), rng)
    return bytes(out)


def absurd_numbers(data: bytes, rng: np.random.Generator) -> bytes:
    """``data`` with one to three of its numbers replaced by absurd ones."""
    found = list(NUMBER.finditer(data))
    if not found:
        return data
    chosen = sorted(rng.choice(len(found), min(len(found), 1 + int(rng.integers(3))),
                             replace=False), reverse=True)
    out = data
    for k in chosen:
        match = found[k]
        out = out[:match.start()] + ABSURD_NUMBERS[int(rng.integers(len(ABSURD_NUMBERS)))] \
            + out[match.end():]
    return out


def damaged_text(data: bytes, rng: np.random.Generator) -> bytes:
    """Text damaged: numbers made absurd half the time, bytes damaged otherwise."""
    return absurd_numbers(data, rng) if rng.random() < 0.5 else damaged_bytes(data, rng)


def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, prefix + (key,))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _paths(item, prefix + (index,))


def damaged_json(data: bytes, rng: np.random.Generator) -> bytes:
    """A JSON document with one value replaced by an absurd one, or a key dropped (its
    bytes damaged a quarter of the time)."""
    if rng.random() < 0.25:
        return damaged_text(data, rng)
    document = json.loads(data)
    paths = [p for p in _paths(document) if p]
    if not paths:
        return damaged_bytes(data, rng)
    path = paths[int(rng.integers(len(paths)))]
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    if isinstance(parent, dict) and rng.random() < 0.3:
        del parent[path[-1]]
    else:
        parent[path[-1]] = ABSURD_VALUES[int(rng.integers(len(ABSURD_VALUES)))]
    return json.dumps(document).encode()


def damaged_npz(data: bytes, rng: np.random.Generator) -> bytes:
    """An npz archive with one array dropped, cast, reshaped, emptied, filled with NaN,
    inf or huge values, turned to text or to objects, or an extra array; or its bytes
    damaged (a third of the time)."""
    if rng.random() < 1 / 3:
        return damaged_bytes(data, rng)
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        arrays = {k: archive[k] for k in archive.files}
    if not arrays:
        return damaged_bytes(data, rng)
    key = sorted(arrays)[int(rng.integers(len(arrays)))]
    value = arrays[key]
    kind = int(rng.integers(9))
    if kind == 0:
        del arrays[key]
    elif kind == 1:
        arrays[key] = value.astype(np.float32 if value.dtype.kind != "f" else np.int64,
                                   copy=True) if value.dtype.kind in "biuf" else np.zeros(3)
    elif kind == 2:
        arrays[key] = value.reshape(-1) if value.ndim != 1 else value.reshape(1, -1)
    elif kind == 3:
        arrays[key] = value[:0] if value.ndim else np.zeros(0)
    elif kind in (4, 5) and value.dtype.kind == "f" and value.size:
        copy = value.copy()
        copy.flat[int(rng.integers(copy.size))] = np.nan if kind == 4 else (
            np.inf if rng.random() < 0.5 else 1e300)
        arrays[key] = copy
    elif kind == 6:
        arrays[key] = np.array([str(v) for v in value.reshape(-1)[:5]])
    elif kind == 7:
        buffer = io.BytesIO()
        np.savez(buffer, **{**arrays, key: np.array([{"x": 1}, None], dtype=object)})
        return buffer.getvalue()
    else:
        arrays["unexpected"] = np.arange(4)
        if value.size:
            arrays[key] = np.repeat(value, 2, axis=0) if value.ndim else value
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def npz_bytes(**arrays) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def is_zip(data: bytes) -> bool:
    return zipfile.is_zipfile(io.BytesIO(data))
