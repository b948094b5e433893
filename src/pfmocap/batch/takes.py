"""The takes of a batch and their options.

A take is a session folder (``session.toml``) or a recording folder that ``pfmocap
import`` knows (videos or image folders with a calibration beside them); the search does
not look inside a take, nor inside the batch's output folder. Options cascade as
Pose2Sim's Config.toml does from session to trial: the batch's ``batch.toml`` (``--config``,
else ``ROOT/batch.toml``), then every ``batch.toml`` in the folders from ROOT down to the
take, then the ``[folders."PATH"]`` tables of the first whose PATH (relative to ROOT) holds
the take; the nearer wins, key by key.

```toml
model = "pca"                # body model
masks = "segmenter"          # how an imported recording's masks are made
exports = ["bvh", "trc"]     # formats written beside each result
[init]                       # pfmocap.pipeline.InitOptions
starts = 4
[track]                      # pfmocap.tracking.TrackerSettings, and level, frames = "A:B"
n_particles = 400
[folders."P01/walk".track]
n_particles = 800
```
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from pfmocap.errors import InputError

CONFIG_NAME = "batch.toml"
TOP_KEYS = {"model", "masks", "exports", "init", "track", "folders"}


@dataclass(frozen=True)
class Take:
    """One take: its folder, its name (the path under ROOT, "/"-separated), whether it is a
    session already (else a recording to import), and its options."""

    path: Path
    name: str
    is_session: bool
    options: dict = field(default_factory=dict, compare=False)


def read_batch_config(path: str | os.PathLike) -> dict:
    """A ``batch.toml``, its keys checked (an InputError naming the file and key)."""
    path = Path(path)
    try:
        with path.open("rb") as stream:
            document = tomllib.load(stream)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise InputError(f"{path}: not a readable batch.toml ({error!s:.120})") from None
    check_options(document, str(path))
    for folder, options in document.get("folders", {}).items():
        if not isinstance(options, dict):
            raise InputError(f"{path}: folders.{folder} must be a table")
        check_options(options, f"{path}, folders.{folder}", nested=False)
    return document


def check_options(options: dict, where: str, nested: bool = True) -> None:
    """Known keys of the right kinds (the values themselves are checked where used)."""
    from pfmocap.pipeline import InitOptions
    from pfmocap.tracking import TrackerSettings

    allowed = TOP_KEYS if nested else TOP_KEYS - {"folders"}
    unknown = set(options) - allowed
    if unknown:
        raise InputError(f"{where}: unknown keys {sorted(unknown)} (known: {sorted(allowed)})")
    tables = {"init": {f.name for f in fields(InitOptions)},
              "track": {f.name for f in fields(TrackerSettings)} | {"level", "frames"}}
    for table, known in tables.items():
        value = options.get(table, {})
        if not isinstance(value, dict):
            raise InputError(f"{where}: {table} must be a table")
        if set(value) - known:
            raise InputError(f"{where}: [{table}] has unknown keys "
                             f"{sorted(set(value) - known)} (known: {sorted(known)})")
    exports = options.get("exports", [])
    if not isinstance(exports, list) or not all(isinstance(e, str) for e in exports):
        raise InputError(f"{where}: exports must be a list of format names")
    for key in ("model", "masks"):
        if key in options and not isinstance(options[key], str):
            raise InputError(f"{where}: {key} must be text")


def merged(base: dict, nearer: dict) -> dict:
    """``base`` with ``nearer``'s keys over it, tables merged key by key."""
    out = dict(base)
    for key, value in nearer.items():
        out[key] = merged(out[key], value) if isinstance(value, dict) and isinstance(
            out.get(key), dict) else value
    return out


def _is_take(folder: Path) -> tuple[bool, bool]:
    """(whether ``folder`` is a take, whether it is a session)."""
    from pfmocap.io.recording import find_recording

    if (folder / "session.toml").is_file():
        return True, True
    try:
        recording = find_recording(folder)
    except InputError:
        return False, False
    return recording.calibration is not None, False


def find_takes(root: str | os.PathLike, config: dict | None = None,
               exclude: Path | None = None) -> list[Take]:
    """Every take under ``root`` (``root`` itself included), sorted by name, each with its
    cascaded options (``config`` first: the batch's own)."""
    root = Path(root).resolve()
    if not root.is_dir():
        raise InputError(f"{root}: no such folder")
    exclude = exclude.resolve() if exclude is not None else None
    folders_table = (config or {}).get("folders", {})
    takes = []
    todo = [root]
    while todo:
        folder = todo.pop()
        if exclude is not None and (folder == exclude or exclude in folder.parents):
            continue
        is_take, is_session = _is_take(folder)
        if is_take:
            name = folder.relative_to(root).as_posix() if folder != root else root.name
            takes.append(Take(folder, name, is_session,
                              _options_for(root, folder, config or {}, folders_table)))
            continue
        todo.extend(sorted((p for p in folder.iterdir() if p.is_dir()
                            and not p.name.startswith(".")), reverse=True))
    return sorted(takes, key=lambda t: t.name)


def _options_for(root: Path, folder: Path, config: dict, folders_table: dict) -> dict:
    options = {k: v for k, v in config.items() if k != "folders"}
    chain = [root, *reversed([p for p in folder.parents if root in p.parents]), folder] \
        if folder != root else [root]
    for level in dict.fromkeys(chain):  # ROOT's own batch.toml is the batch's, read once
        own = level / CONFIG_NAME
        if own.is_file() and level != root:
            options = merged(options, {k: v for k, v in read_batch_config(own).items()
                                       if k != "folders"})
    relative = folder.relative_to(root).as_posix() if folder != root else "."
    for prefix, table in sorted(folders_table.items(), key=lambda item: len(item[0])):
        if relative == prefix or relative.startswith(prefix.rstrip("/") + "/"):
            options = merged(options, table)
    return options
