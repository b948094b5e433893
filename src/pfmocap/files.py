"""Files, on the ground floor (every room may use them): outputs written safely — a file
appears under its name only once it is complete, and ``--overwrite`` replaces only a
folder pfmocap wrote — and text tables of numbers read with errors that name the file and
line."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pfmocap.errors import InputError


@contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds.

    On an error the temporary file is removed and ``path`` is left as it was.
    """
    path = check_output_file(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix,
                                         dir=path.parent)
    os.close(handle)
    try:
        yield Path(temporary)
        if path.exists():
            mode = path.stat().st_mode & 0o7777
        else:  # what open() would have given: 0o666 less the umask
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(temporary, mode)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def check_output_file(path: str | os.PathLike, example: str = "output") -> Path:
    """``path``, where an output file is to be written: not a folder (an error naming it
    otherwise, with ``example`` as a file name in it; call it before the work, so that the
    work is not lost at the end)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path} is a folder, not a file name: name the output file (e.g. "
                         f"{path / example})")
    return path


def check_replaceable(path: str | os.PathLike, what: str, marks: tuple[str, ...],
                      overwrite: bool) -> Path:
    """``path``, where an output folder (a ``what``) is to be written: absent, or — with
    ``overwrite`` — a folder that pfmocap wrote, which holds one of ``marks`` (its
    manifest: session.toml, tracking.npz, demo.json). Anything else there is refused with
    an :class:`~pfmocap.errors.InputError` before any work, and nothing is removed."""
    path = Path(path)
    if not path.exists():
        return path
    if not overwrite:
        raise InputError(f"{path} already exists (choose another --out, or --overwrite)")
    if not path.is_dir():
        raise InputError(f"{path} is a file, not a {what} folder: not overwritten")
    if not any((path / mark).is_file() for mark in marks):
        raise InputError(f"{path} exists and is not a {what} folder pfmocap wrote (it has no "
                         f"{' or '.join(marks)}): not overwritten; remove it yourself or "
                         "choose another --out")
    return path


#: the most an array of a .npz may claim to hold (a damaged header can claim petabytes)
MAX_ARRAY_BYTES = 8 << 30


def read_npz(path: str | os.PathLike, what: str) -> dict:
    """Every array of the .npz at ``path`` (a ``what``: "tracking result", …), each header
    checked before its data is read; a missing, damaged or oversized file is an
    :class:`~pfmocap.errors.InputError` naming it."""
    import zipfile
    import zlib

    import numpy as np

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such {what} file")
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                with archive.open(info) as stream:
                    version = np.lib.format.read_magic(stream)
                    read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) \
                        else np.lib.format.read_array_header_2_0
                    shape, _, dtype = read_header(stream)
                if dtype.hasobject:
                    raise InputError(f"{path}: {info.filename} holds Python objects, not "
                                     f"numbers (a {what} never does)")
                claimed = int(np.prod(shape, dtype=object)) * dtype.itemsize
                if claimed > MAX_ARRAY_BYTES:
                    raise InputError(f"{path}: {info.filename} claims {claimed:.3g} bytes: a "
                                     f"damaged {what}")
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except InputError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, KeyError,
            MemoryError, NotImplementedError, RuntimeError) as error:
        # (NotImplementedError: an unknown compression method; RuntimeError: encrypted)
        raise InputError(f"{path}: not a readable {what} ({type(error).__name__}: "
                         f"{error})") from None


def write_npz(path: str | os.PathLike, **arrays) -> Path:
    """``np.savez_compressed`` that writes the same bytes for the same arrays (fixed zip
    timestamps), atomically."""
    import zipfile

    import numpy as np

    path = Path(path)
    with atomic_output(path) as temporary:
        with zipfile.ZipFile(temporary, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            for name, value in arrays.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                with archive.open(info, "w", force_zip64=True) as stream:
                    np.lib.format.write_array(stream, np.asanyarray(value), allow_pickle=False)
    return path


def read_number_rows(path: str | os.PathLike, what: str) -> tuple[Path, list[list[float]]]:
    """A text file of numbers: (its path, one list of the numbers a line); ``what`` the
    file is (for the errors: "the bodytrack pose file …")."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or "not a text file"
        raise InputError(f"cannot read the {what} file {path}: {reason}") from None
    rows = []
    for number, line in enumerate(text.splitlines(), 1):
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:
            raise InputError(f"{path}, line {number}: a value that is not a number") from None
    return path, rows
