"""A user's recording — videos or image folders, one a camera, and a calibration — turned
into a session folder (:mod:`pfmocap.io.session`).

:func:`find_recording` knows the layouts of the tools users come from:

* a folder of videos (``*.mp4``, ``*.avi``, ``*.mov``, ``*.mkv``), one a camera, or of
  image folders (``<camera>/000000.png …``);
* Pose2Sim: ``videos/camNN.mp4`` with ``calibration/`` beside (its ``*.toml``, or a
  Qualisys ``*.qca.txt``);
* FreeMoCap: ``synchronized_videos/`` with ``*calibration*.toml`` in the recording folder
  or the one above;
* EasyMocap: ``videos/`` or ``images/<camera>/`` with ``intri.yml`` and ``extri.yml``.

:func:`import_recording` matches the cameras to the calibration (by name, else by sorted
order when the counts agree), checks each calibration's image size against its video's,
brings the world to pfmocap's frame (z up, metres: see :func:`world_frame_change`), and
writes the session: ``frames/<camera>`` are links to the user's videos or image folders
(nothing is re-encoded), ``calibration.toml`` holds the cameras as pfmocap uses them, and
``session.toml``'s ``[import]`` table records where everything came from and what was
changed.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pfmocap.errors import InputError
from pfmocap.files import check_replaceable
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.io.session import (
    IMAGE_SUFFIXES,
    SESSION_MARKS,
    VIDEO_SUFFIXES,
    ImageSequence,
    check_camera_name,
)

#: image sizes may differ from the calibration's by this many pixels a side, the video's
#: frame padded or cropped at its right and bottom to the codec's 16-pixel blocks
#: (1080 → 1088): pixel coordinates are then the calibration's own
BLOCK_PADDING = 16


@dataclass
class CameraSource:
    """One camera's recording: a video file or a folder of numbered images."""

    name: str
    path: Path

    @property
    def is_video(self) -> bool:
        return self.path.is_file()


@dataclass
class Recording:
    """What :func:`find_recording` found: the cameras' sources, the calibration file (if
    one lies in the layout) and the layout's name."""

    root: Path
    sources: list[CameraSource]
    calibration: Path | None
    layout: str
    notes: list[str] = field(default_factory=list)


def _videos(folder: Path) -> list[CameraSource]:
    return [CameraSource(p.stem, p) for p in sorted(folder.iterdir())
            if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES and not p.name.startswith(".")]


def _image_folders(folder: Path) -> list[CameraSource]:
    sources = []
    for sub in sorted(folder.iterdir()):
        if sub.is_dir() and not sub.name.startswith(".") and any(
                p.suffix.lower() in IMAGE_SUFFIXES for p in sub.iterdir()):
            sources.append(CameraSource(sub.name, sub))
    return sources


def _calibration_in(folder: Path) -> Path | None:
    """A calibration file the layouts keep in ``folder``, if there is one."""
    if not folder.is_dir():
        return None
    if (folder / "intri.yml").is_file() and (folder / "extri.yml").is_file():
        return folder / "intri.yml"
    for pattern in ("*.qca.txt", "*calibration*.toml", "Calib*.toml", "*.toml", "*.xcp"):
        found = sorted(p for p in folder.glob(pattern) if p.name not in ("Config.toml",
                                                                           "session.toml"))
        if found:
            return found[0]
    return None


def find_recording(root: str | os.PathLike) -> Recording:
    """The cameras and calibration of a recording folder, whatever its layout (see the
    module's docstring)."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: no such recording folder")
    candidates = [("pose2sim/easymocap videos", root / "videos", _videos),
                  ("freemocap", root / "synchronized_videos", _videos),
                  ("easymocap images", root / "images", _image_folders),
                  ("videos", root, _videos),
                  ("image folders", root, _image_folders)]
    for layout, folder, finder in candidates:
        if not folder.is_dir():
            continue
        sources = finder(folder)
        if not sources:
            continue
        calibration = (_calibration_in(root / "calibration") or _calibration_in(root)
                       or (_calibration_in(root.parent) if layout == "freemocap" else None))
        return Recording(root, sources, calibration, layout)
    raise InputError(f"{root}: no videos ({', '.join(VIDEO_SUFFIXES)}) or image folders found "
                     "here, nor in videos/, synchronized_videos/ or images/")


# matching cameras ---------------------------------------------------------------------------
def _digits(name: str) -> str:
    numbers = re.findall(r"\d+", name)
    return str(int(numbers[-1])) if numbers else ""


def match_cameras(sources: list[CameraSource], rig: CameraRig, where: str
                  ) -> list[tuple[CameraSource, Camera]]:
    """Each source with its calibrated camera: by name (exactly, then ignoring case and
    separators, then by the number in the name), else by sorted order when the counts
    agree; else an error listing both sides."""
    def plain(name: str) -> str:
        return re.sub(r"[^a-z0-9]", "", name.lower())

    for key in (str, plain, _digits):
        by_key = {}
        for camera in rig:
            by_key.setdefault(key(camera.name), []).append(camera)
        if all(len(by_key.get(key(s.name), [])) == 1 for s in sources) and \
                len({key(s.name) for s in sources}) == len(sources):
            return [(s, by_key[key(s.name)][0]) for s in sources]
    if len(sources) == len(rig):
        return list(zip(sources, sorted(rig, key=lambda c: c.name), strict=True))
    raise InputError(f"{where}: cannot match the recording's {len(sources)} cameras "
                     f"({', '.join(s.name for s in sources)}) to the calibration's "
                     f"{len(rig)} ({', '.join(rig.names)}): name them alike, or give as many "
                     "cameras as the calibration has")


# image sizes --------------------------------------------------------------------------------
@dataclass(frozen=True)
class SourceInfo:
    """A camera source's frame size (width, height), frame count and frame rate (None for
    image folders)."""

    size: tuple[int, int]
    n_frames: int
    fps: float | None
    numbers: list[int]


def probe_source(source: CameraSource) -> SourceInfo:
    """The frame size, count and rate of a video or image folder (reading its first frame)."""
    if source.is_video:
        capture = cv2.VideoCapture(str(source.path))
        if not capture.isOpened():
            raise InputError(f"{source.path}: camera {source.name!r}: cannot open the video")
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        fps = float(capture.get(cv2.CAP_PROP_FPS)) or None
        ok, first = capture.read()
        capture.release()
        if not ok or first is None:
            raise InputError(f"{source.path}: camera {source.name!r}: the video has no "
                             "readable frame")
        return SourceInfo((first.shape[1], first.shape[0]), count, fps, list(range(count)))
    sequence = ImageSequence(source.path)
    numbers = sequence.numbers
    if not numbers:
        raise InputError(f"{source.path}: camera {source.name!r}: no numbered images")
    first = sequence.read(numbers[0])
    return SourceInfo((first.shape[1], first.shape[0]), len(numbers), None, numbers)


def fit_image_size(camera: Camera, size: tuple[int, int], where: str) -> tuple[Camera, str]:
    """The camera for frames of ``size``, and what was changed: the same camera where the
    sizes agree or differ by at most :data:`BLOCK_PADDING` pixels a side (a frame padded or
    cropped at its right and bottom: pixel coordinates unchanged), its intrinsics scaled
    where the frame is the calibrated one resized; else an error."""
    width, height = size
    cal_width, cal_height = camera.size
    if (width, height) == (cal_width, cal_height):
        return camera, ""
    if (width, height) == (cal_height, cal_width):
        raise InputError(f"{where}: camera {camera.name!r} is calibrated for {cal_width}×"
                         f"{cal_height} but its frames are {width}×{height}: turned by 90°; "
                         "calibrate the frames as they are recorded")
    if abs(width - cal_width) <= BLOCK_PADDING and abs(height - cal_height) <= BLOCK_PADDING:
        return (Camera(camera.name, (width, height), camera.K, camera.distortion, camera.R,
                       camera.t),
                f"frames {width}×{height} against the calibration's {cal_width}×{cal_height}: "
                "taken as padded or cropped at the right and bottom (pixels unchanged)")
    sx, sy = width / cal_width, height / cal_height
    if abs(sx - sy) <= 1e-3 * max(sx, sy):
        K = camera.K.copy()
        K[0] *= sx
        K[1] *= sy
        K[0, 2] = (camera.K[0, 2] + 0.5) * sx - 0.5  # pixel centres at integers
        K[1, 2] = (camera.K[1, 2] + 0.5) * sy - 0.5
        return (Camera(camera.name, (width, height), K, camera.distortion, camera.R, camera.t),
                f"frames {width}×{height} are the calibration's {cal_width}×{cal_height} "
                f"scaled ×{sx:.4g}: intrinsics scaled")
    raise InputError(f"{where}: camera {camera.name!r} is calibrated for {cal_width}×"
                     f"{cal_height} but its frames are {width}×{height} (neither padding to "
                     f"{BLOCK_PADDING}-pixel blocks nor a uniform scale)")


# the world frame ----------------------------------------------------------------------------
#: camera heights above the floor that a capture set-up has, in metres
PLAUSIBLE_HEIGHTS = (0.1, 6.0)
#: median camera distances (file units) that mean millimetres
MILLIMETRES_FROM = 50.0


@dataclass(frozen=True)
class WorldChange:
    """World points X (file's frame) → pfmocap's: X' = scale · rotation · X."""

    rotation: np.ndarray
    scale: float
    notes: tuple[str, ...]

    @property
    def is_identity(self) -> bool:
        return self.scale == 1.0 and np.allclose(self.rotation, np.eye(3))


def _up_score(centres: np.ndarray, axes: np.ndarray, up: np.ndarray) -> float:
    """How well ``up`` fits cameras as people mount them: above the floor, at plausible
    heights, looking level or down."""
    heights = centres @ up
    looking = axes @ up
    score = np.mean((heights > PLAUSIBLE_HEIGHTS[0]) & (heights < PLAUSIBLE_HEIGHTS[1]))
    return float(score + np.mean(looking < 0.35) + 0.5 * np.mean(np.abs(looking) < 0.7))


def world_frame_change(rig: CameraRig) -> WorldChange:
    """The change that brings a calibration's world to pfmocap's: metres (millimetres are
    recognised by the cameras' median distance from the origin, over 50), and z up (of the
    six axis directions the one that best puts the cameras above the floor at plausible
    heights, looking level or down; z where it is as good as any). The floor is taken to
    be z = 0 of the file; a note says where the cameras then stand."""
    centres = np.array([c.centre for c in rig])
    axes = np.array([c.R[2] for c in rig])  # optical axes in the world
    notes = []
    scale = 1.0
    if np.median(np.linalg.norm(centres, axis=1)) > MILLIMETRES_FROM:
        scale = 1e-3
        notes.append("translations in millimetres: scaled to metres")
    centres = centres * scale
    directions = np.vstack([np.eye(3), -np.eye(3)])
    scores = [_up_score(centres, axes, d) for d in directions]
    best = int(np.argmax(scores))
    rotation = np.eye(3)
    if scores[best] > scores[2] + 1e-9:
        up = directions[best]
        # the rotation taking ``up`` to +z about the axis perpendicular to both
        axis = np.cross(up, [0.0, 0.0, 1.0])
        if np.linalg.norm(axis) < 1e-9:  # −z up: half a turn about x
            rotation = np.diag([1.0, -1.0, -1.0])
        else:
            angle = np.arccos(np.clip(up[2], -1.0, 1.0))
            rotation, _ = cv2.Rodrigues(axis / np.linalg.norm(axis) * angle)
        name = "+-"[best // 3] + "xyz"[best % 3]
        notes.append(f"the world's {name} axis points up: turned to z up")
    heights = (centres @ rotation.T)[:, 2]
    notes.append("camera heights above z = 0: " + ", ".join(f"{h:.2f}" for h in heights)
                 + " m")
    if not np.all((heights > PLAUSIBLE_HEIGHTS[0]) & (heights < PLAUSIBLE_HEIGHTS[1])):
        notes.append(f"warning: some cameras are not {PLAUSIBLE_HEIGHTS[0]}–"
                     f"{PLAUSIBLE_HEIGHTS[1]} m above z = 0: is the floor at z = 0?")
    return WorldChange(rotation, scale, tuple(notes))


def change_world(camera: Camera, change: WorldChange) -> Camera:
    """The camera in the changed world: x_c' = s (R Qᵀ X' / s + t) = R Qᵀ X' + s t."""
    return Camera(camera.name, camera.size, camera.K, camera.distortion,
                  camera.R @ change.rotation.T, change.scale * camera.t)


# the session --------------------------------------------------------------------------------
def _link(target: Path, link: Path) -> str:
    """A symbolic link to ``target`` (absolute), or a copy where links cannot be made."""
    try:
        link.symlink_to(target.resolve(), target_is_directory=target.is_dir())
        return "linked"
    except OSError:
        if target.is_dir():
            shutil.copytree(target, link)
        else:
            shutil.copy2(target, link)
        return "copied"


def parse_frame_range(text: str | None) -> tuple[int, int | None]:
    """``"A:B"`` → (A, B) (B excluded, None: to the end); None → (0, None)."""
    if text is None:
        return 0, None
    match = re.fullmatch(r"\s*(\d*)\s*:\s*(\d*)\s*", text)
    if not match:
        raise InputError(f"--frames must be A:B (frames A to B − 1, from 0), got {text!r}")
    start = int(match.group(1) or 0)
    stop = int(match.group(2)) if match.group(2) else None
    if stop is not None and stop <= start:
        raise InputError(f"--frames {text}: the range is empty")
    return start, stop


def import_recording(recording: str | os.PathLike, out: str | os.PathLike,
                     calibration: str | os.PathLike | None = None,
                     frames: tuple[int, int | None] = (0, None), fps: float | None = None,
                     overwrite: bool = False) -> Path:
    """Write the session folder ``out`` for a recording (see the module's docstring);
    returns its path."""
    from pfmocap.io.calibration import read_calibration

    found = find_recording(recording)
    out = check_replaceable(out, "session", SESSION_MARKS, overwrite)
    calibration = Path(calibration) if calibration is not None else found.calibration
    if calibration is None:
        raise InputError(f"{found.root}: no calibration found in the recording; give one with "
                         "--calibration (calibration.toml, .qca.txt, .xcp, intri.yml, …) or "
                         "make one with `pfmocap calibrate`")
    rig = read_calibration(calibration)
    for source in found.sources:
        check_camera_name(source.name, str(source.path))
    pairs = match_cameras(found.sources, rig, str(calibration))
    infos = {s.name: probe_source(s) for s in found.sources}
    start, stop = _frame_range(found.root, infos, frames)
    fps = _frame_rate(found.root, infos, fps)
    change = world_frame_change(CameraRig([camera for _, camera in pairs]))
    cameras, notes = [], list(change.notes)
    for source, camera in pairs:
        fitted, note = fit_image_size(camera, infos[source.name].size, str(calibration))
        if note:
            notes.append(f"{source.name}: {note}")
        fitted = change_world(fitted, change)
        cameras.append(Camera(source.name, fitted.size, fitted.K, fitted.distortion, fitted.R,
                              fitted.t))
    first = _first_image_number(found.root, infos, start, stop)
    imported = {"recording": str(found.root.resolve()), "layout": found.layout,
                "calibration": str(Path(calibration).resolve()),
                "sources": {s.name: str(s.path.resolve()) for s in found.sources},
                "calibration_cameras": {s.name: c.name for s, c in pairs},
                "world_rotation": change.rotation.tolist(), "world_scale": change.scale,
                "notes": notes}
    return _write_session(out, found.sources, CameraRig(cameras), fps, first, stop - start,
                          imported)


def _frame_range(root: Path, infos: dict, frames: tuple[int, int | None]) -> tuple[int, int]:
    """The frames (start, stop) to import, within every camera's."""
    counts = {name: info.n_frames for name, info in infos.items()}
    start, stop = frames
    if stop is None:
        if len(set(counts.values())) > 1:
            raise InputError(f"{root}: the cameras have different frame counts ("
                             + ", ".join(f"{n} {c}" for n, c in counts.items())
                             + "): are they synchronised? give --frames A:B within all")
        stop = min(counts.values())
    short = {n: c for n, c in counts.items() if c < stop}
    if short:
        raise InputError(f"{root}: --frames {start}:{stop} runs past the end of "
                         + ", ".join(f"{n} ({c} frames)" for n, c in short.items()))
    if start >= stop:
        raise InputError(f"{root}: --frames {start}:{stop} is empty")
    return start, stop


def _frame_rate(root: Path, infos: dict, fps: float | None) -> float:
    """``fps``, or the videos' common frame rate."""
    rates = {info.fps for info in infos.values() if info.fps}
    if fps is None:
        if not rates:
            raise InputError(f"{root}: image folders carry no frame rate; give --fps")
        if max(rates) - min(rates) > 0.01 * max(rates):
            raise InputError(f"{root}: the videos' frame rates differ ("
                             + ", ".join(f"{n} {i.fps:g}" for n, i in infos.items())
                             + "); give --fps")
        fps = float(np.median(sorted(rates)))
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(f"--fps must be a positive number, got {fps}")
    return fps


def _first_image_number(root: Path, infos: dict, start: int, stop: int) -> int:
    """The number of the first imported image, the same in every camera, without gaps."""
    numbers_by_camera = {name: info.numbers for name, info in infos.items()}
    if any(numbers[start:stop] != list(range(numbers[start], numbers[start] + stop - start))
           for numbers in numbers_by_camera.values()):
        raise InputError(f"{root}: the image numbers have gaps within --frames "
                         f"{start}:{stop}")
    first = {n: numbers[start] for n, numbers in numbers_by_camera.items()}
    if len(set(first.values())) > 1:
        raise InputError(f"{root}: the cameras' image numbers start differently ("
                         + ", ".join(f"{n} {f}" for n, f in first.items()) + ")")
    return int(next(iter(first.values())))


def _write_session(out: Path, sources, rig: CameraRig, fps: float, first_frame: int,
                   n_frames: int, imported: dict) -> Path:
    """The session folder, written as OUT.partial (the sources linked, the calibration,
    session.toml) and renamed ``out`` when whole."""
    import tomli_w

    from pfmocap.io.calibration import write_calibration_toml

    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    (partial / "frames").mkdir(parents=True)
    how = {}
    for source in sources:
        suffix = source.path.suffix.lower() if source.is_video else ""
        how[source.name] = _link(source.path, partial / "frames" / f"{source.name}{suffix}")
    write_calibration_toml(rig, partial / "calibration.toml",
                           metadata={"source": imported["calibration"]})
    document = {"fps": float(fps), "first_frame": first_frame, "n_frames": int(n_frames),
                "cameras": [c.name for c in rig], "subject": {},
                "import": {**imported, "frames": how}}
    with open(partial / "session.toml", "wb") as stream:
        tomli_w.dump(document, stream)
    if out.exists():
        shutil.rmtree(out)
    partial.rename(out)
    return out
