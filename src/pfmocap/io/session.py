"""Session folders: synchronised camera frames with their calibration, and the truth if known.

```
session/
  session.toml        fps, first_frame, n_frames, cameras, [subject] notes
  calibration.toml
  frames/<camera>/000000.png …   or  frames/<camera>.mp4
  masks/<camera>/000000.png …    optional foreground masks
  background/<camera>.png        optional empty-scene plates
  truth.npz                      optional: joint_names, positions (T, J, 3),
                                 states (T, D), shape, model
  keypoints.npz                  optional 2D body keypoints (pfmocap.vision.keypoints)
```

Frame t of the session (0 … n_frames − 1) is image number first_frame + t. A
PARSEC bodytrack sequence folder (``CAM*/``, ``FG*/``, ``CALIB/``) opens as a
session too. Frames and masks are read when asked for, so long sessions don't
load into memory.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pfmocap.errors import InputError
from pfmocap.files import atomic_output, read_npz
from pfmocap.geometry.camera import CameraRig
from pfmocap.io.calibration import read_bodytrack_calibration, read_calibration_toml

#: a camera name must be a plain file name: it names the session's files (no separator, no
#: "..", nothing absolute: a session reads and writes inside its own folder only)
SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
#: what marks a session folder pfmocap wrote (``--overwrite`` replaces nothing else)
SESSION_MARKS = ("session.toml",)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")
TRUTH_KEYS = ("joint_names", "positions", "states", "shape")
BODYTRACK_FPS = 30.0  # bodytrack folders carry no frame rate
#: a video frame this few ahead is reached by decoding the frames between (a seek costs
#: ~0.7 s of a 1080×1920 H.264 video, a decoded frame ~10 ms)
SKIP_READING = 48


def _numbered_images(folder: Path) -> dict[int, Path]:
    """Image files of a folder by the number in their name (000012.png → 12)."""
    images = {}
    for path in folder.iterdir():
        digits = re.findall(r"\d+", path.stem)
        if path.suffix.lower() in IMAGE_SUFFIXES and digits:
            images[int(digits[-1])] = path
    return images


class ImageSequence:
    """One camera's frames (or masks): numbered image files, or a video read on demand."""

    def __init__(self, source: Path, grey: bool = False) -> None:
        self.source = source
        self.grey = grey
        self._images = _numbered_images(source) if source.is_dir() else None
        self._video: cv2.VideoCapture | None = None
        self._next = 0

    def __getstate__(self) -> dict:
        """Pickled without the open video (the initialiser's worker processes get the
        session): a copy opens its own on first read."""
        return {**self.__dict__, "_video": None, "_next": 0}

    def __contains__(self, number: int) -> bool:
        if self._images is not None:
            return number in self._images
        return 0 <= number < self.video_length

    @property
    def numbers(self) -> list[int]:
        return sorted(self._images) if self._images is not None else list(
            range(self.video_length))

    def image_path(self, number: int) -> Path | None:
        """The file of image ``number`` (None for a video, or where there is none)."""
        return self._images.get(number) if self._images is not None else None

    @property
    def video_length(self) -> int:
        return int(self._capture().get(cv2.CAP_PROP_FRAME_COUNT))

    def _capture(self) -> cv2.VideoCapture:
        if self._video is None:
            self._video = cv2.VideoCapture(str(self.source))
            if not self._video.isOpened():
                raise InputError(f"{self.source}: cannot open the video")
        return self._video

    def read(self, number: int) -> np.ndarray | None:
        """Image ``number``, or None where there is none."""
        if self._images is not None:
            path = self._images.get(number)
            if path is None:
                return None
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE if self.grey
                               else cv2.IMREAD_UNCHANGED)
            if image is None:
                raise InputError(f"{path}: cannot read the image")
            return eight_bit(image, str(path))
        capture = self._capture()
        if self._next < number <= self._next + SKIP_READING:  # decoding beats seeking
            while self._next < number and capture.grab():
                self._next += 1
        if number != self._next:
            capture.set(cv2.CAP_PROP_POS_FRAMES, number)
        ok, image = capture.read()
        self._next = number + 1
        if not ok:
            return None
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if self.grey else image


@dataclass
class Session:
    """A loaded session: ``cameras``, ``n_frames``, ``fps``, lazy frame and mask access,
    and ``truth`` (a mapping with the keys of truth.npz) when the session has one."""

    path: Path
    cameras: CameraRig
    fps: float
    n_frames: int
    first_frame: int
    frames_by_camera: dict[str, ImageSequence]
    masks_by_camera: dict[str, ImageSequence] = field(default_factory=dict)
    backgrounds: dict[str, Path] = field(default_factory=dict)
    subject: dict = field(default_factory=dict)
    truth_path: Path | None = None
    _keypoints: object = field(default=None, repr=False)

    @property
    def keypoints(self):
        """The session's 2D keypoints (:class:`pfmocap.vision.keypoints.SessionKeypoints`,
        read once), or None where it has no ``keypoints.npz``."""
        if self._keypoints is None:
            from pfmocap.vision.keypoints import FILE_NAME, read_keypoints

            path = self.path / FILE_NAME
            if not path.is_file():
                return None
            self._keypoints = read_keypoints(path, self.cameras.names)
        return self._keypoints

    def attach_keypoints(self, keypoints) -> None:
        """Use ``keypoints`` (:class:`pfmocap.vision.keypoints.SessionKeypoints`, e.g. found
        in memory for a read-only folder) instead of ``keypoints.npz``."""
        self._keypoints = keypoints

    def forget_keypoints(self) -> None:
        """Read ``keypoints.npz`` again when next asked (after writing it)."""
        self._keypoints = None

    def _camera_name(self, camera: int | str) -> str:
        return self.cameras[camera].name

    def _number(self, t: int) -> int:
        if not 0 <= t < self.n_frames:
            raise InputError(f"{self.path}: frame {t} is outside 0…{self.n_frames - 1}")
        return self.first_frame + int(t)

    def frame(self, t: int, camera: int | str) -> np.ndarray:
        """The image of ``camera`` (index or name) at frame ``t``."""
        image = self.picture(t, camera)
        if image is None:
            raise InputError(f"{self.path}: camera {self._camera_name(camera)!r} has no "
                             f"image for frame {t}")
        return image

    def picture(self, t: int, camera: int | str) -> np.ndarray | None:
        """The image of ``camera`` at frame ``t``, or None where the camera has none (a
        dropped frame: the frame is tracked with the other cameras)."""
        name = self._camera_name(camera)
        image = self.frames_by_camera[name].read(self._number(t))
        return None if image is None else self._sized(image, name, t, "picture")

    def missing_pictures(self) -> dict[str, list[int]]:
        """The session frames each camera has no picture for (cameras with none left out)."""
        missing = {}
        for name, source in self.frames_by_camera.items():
            have = set(source.numbers)
            gaps = [t for t in range(self.n_frames) if self.first_frame + t not in have]
            if gaps:
                missing[name] = gaps
        return missing

    def mask(self, t: int, camera: int | str) -> np.ndarray | None:
        """The foreground mask (bool) of ``camera`` at frame ``t``; None where there is none."""
        name = self._camera_name(camera)
        masks = self.masks_by_camera.get(name)
        image = None if masks is None else masks.read(self._number(t))
        return None if image is None else self._sized(image, name, t, "mask") > 127

    def _sized(self, image: np.ndarray, name: str, t: int, what: str) -> np.ndarray:
        """``image`` if it is of the size the calibration gives camera ``name``."""
        width, height = self.cameras[name].size
        if image.shape[:2] != (height, width):
            raise InputError(f"{self.path}: camera {name!r}'s {what} of frame {t} is "
                             f"{image.shape[1]}×{image.shape[0]}, its calibration's "
                             f"{width}×{height} (a calibration of other pictures; `pfmocap "
                             "import` fits one whose size differs by a scale)")
        return image

    @property
    def has_masks(self) -> bool:
        return bool(self.masks_by_camera)

    def background(self, camera: int | str) -> np.ndarray | None:
        """The empty-scene plate of ``camera``, if the session has one."""
        path = self.backgrounds.get(self._camera_name(camera))
        if path is None:
            return None
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise InputError(f"{path}: cannot read the image")
        return image

    @property
    def truth(self) -> Mapping[str, np.ndarray] | None:
        """truth.npz's arrays (joint_names, positions, states, shape, model), or None."""
        if self.truth_path is None:
            return None
        truth = read_npz(self.truth_path, "ground truth")
        missing = [k for k in TRUTH_KEYS if k not in truth]
        if missing:
            raise InputError(f"{self.truth_path}: missing {', '.join(missing)}")
        _check_truth(self.truth_path, truth)
        return truth


def _check_truth(path: Path, truth: Mapping[str, np.ndarray]) -> None:
    """truth.npz's arrays of their shapes and kinds: T frames of J joints' positions and
    of D-value states, a shape vector, as many joint names as joints; finite numbers."""
    positions, states, shape, names = (truth[k] for k in ("positions", "states", "shape",
                                                          "joint_names"))
    if positions.ndim != 3 or positions.shape[2] != 3 or states.ndim != 2 \
            or len(states) != len(positions) or shape.ndim != 1 or names.shape != (
                positions.shape[1],) or names.dtype.kind != "U":
        raise InputError(f"{path}: the truth must hold positions (T, J, 3), states (T, D), a "
                         f"shape vector and J joint names; got {positions.shape}, "
                         f"{states.shape}, {shape.shape} and {names.shape} {names.dtype}")
    for key in ("positions", "states", "shape"):
        if not np.issubdtype(truth[key].dtype, np.number) or not np.isfinite(truth[key]).all():
            raise InputError(f"{path}: {key} must be finite numbers")


def _session_toml(path: Path) -> dict:
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: not valid TOML ({error})") from None
    except OSError as error:
        raise InputError(f"{path}: cannot read it ({error.strerror})") from None


def eight_bit(image: np.ndarray, where: str) -> np.ndarray:
    """A picture as the vision room takes it: uint8, grey or BGR. 16-bit pictures keep
    their high byte, floating-point ones are read as 0–1 (or 0–255 where they exceed 1),
    an alpha channel is dropped."""
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[..., :3]
    if image.dtype == np.uint8:
        return image
    if image.dtype == np.uint16:
        return (image >> 8).astype(np.uint8)
    if np.issubdtype(image.dtype, np.floating):
        finite = np.nan_to_num(image, nan=0.0, posinf=0.0, neginf=0.0)
        scale = 255.0 if finite.max(initial=0.0) <= 1.0 else 1.0
        return np.clip(finite * scale + 0.5, 0, 255).astype(np.uint8)
    raise InputError(f"{where}: pictures of {image.dtype} are not read (8 or 16 bits, or "
                     "floating point)")


def check_camera_name(name: str, where: str) -> None:
    """Refuse a camera name that cannot name a session's files (see SAFE_NAME)."""
    if not SAFE_NAME.match(name):
        raise InputError(f"{where}: the camera name {name!r} cannot name session files "
                         "(letters, digits, '_', '-', '.' only, not starting with '.')")


def _checked_settings(settings: dict, where: Path) -> dict:
    """session.toml's values, each of the type it must have (else an error naming it)."""
    def refuse(key: str, what: str) -> None:
        raise InputError(f"{where}: {key} must be {what}, got {settings[key]!r}")

    cameras = settings.get("cameras")
    if cameras is not None and (not isinstance(cameras, list) or not cameras
                                or not all(isinstance(n, str) for n in cameras)):
        refuse("cameras", "a list of camera names")
    for key, least in (("first_frame", 0), ("n_frames", 1)):
        value = settings.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or value < least):
            refuse(key, f"a whole number ≥ {least}")
    fps = settings.get("fps")
    if fps is not None and (isinstance(fps, bool) or not isinstance(fps, int | float)
                            or not math.isfinite(fps) or fps <= 0):
        refuse("fps", "a positive number")
    if not isinstance(settings.get("subject", {}), dict):
        refuse("subject", "a table")
    return settings


def _frame_sources(folder: Path, names: list[str], what: str, grey: bool,
                   required: bool) -> dict[str, ImageSequence]:
    sources = {}
    for name in names:
        directory = folder / name
        videos = [folder / f"{name}{suffix}" for suffix in VIDEO_SUFFIXES]
        if directory.is_dir():
            sources[name] = ImageSequence(directory, grey)
        elif any(v.is_file() for v in videos):
            sources[name] = ImageSequence(next(v for v in videos if v.is_file()), grey)
        elif required:
            raise InputError(f"{folder}: no {what} for camera {name!r} (expected "
                             f"{name}/000000.png … or {name}.mp4)")
    return sources


def frame_ranges(frames) -> str:
    """Frame numbers in words, runs joined: [5, 6, 7, 9] → "5–7, 9"."""
    numbers = sorted(int(t) for t in frames)
    runs: list[list[int]] = []
    for t in numbers:
        if runs and t == runs[-1][1] + 1:
            runs[-1][1] = t
        else:
            runs.append([t, t])
    return ", ".join(f"{a}" if a == b else f"{a}–{b}" for a, b in runs)


def _frames_seen_twice(frames: dict[str, ImageSequence], first: int) -> int:
    """How many frames from ``first`` on, up to the last that two cameras (one, for a
    single camera) have a picture of: a camera's dropped frames inside are tracked with the
    others; the tail one camera alone filmed is left out."""
    counts = Counter(n for source in frames.values() for n in set(source.numbers))
    enough = min(2, len(frames))
    seen = [n for n, count in counts.items() if count >= enough and n >= first]
    return max(seen) - first + 1 if seen else 0


def load_session(path: str | os.PathLike, fps: float | None = None) -> Session:
    """Open a session folder, or a PARSEC bodytrack sequence folder."""
    path = Path(path)
    if not path.is_dir():
        raise InputError(f"{path}: no such session folder")
    if not (path / "session.toml").is_file() and (path / "CALIB").is_dir():
        return _load_bodytrack(path, fps)
    if not (path / "session.toml").is_file():
        hint = ""
        if any(p.suffix.lower() in VIDEO_SUFFIXES for folder in (path, path / "videos")
               if folder.is_dir() for p in folder.iterdir()):
            hint = (f"; it holds videos: make a session of them with `pfmocap import {path} "
                    "--out SESSION`")
        raise InputError(f"{path}: not a session (no session.toml, and no bodytrack "
                         f"CALIB/){hint}")
    settings = _checked_settings(_session_toml(path / "session.toml"), path / "session.toml")
    calibration = path / "calibration.toml"
    if not calibration.is_file():
        raise InputError(f"{path}: no calibration.toml")
    rig = read_calibration_toml(calibration)
    names = [str(n) for n in settings.get("cameras", rig.names)]
    for name in names:
        check_camera_name(name, str(path / "session.toml"))
    missing = [n for n in names if n not in rig.names]
    if missing:
        raise InputError(f"{path / 'session.toml'}: cameras {missing} are not in "
                         f"calibration.toml ({rig.names})")
    rig = CameraRig([rig[n] for n in names])
    frames = _frame_sources(path / "frames", names, "frames", grey=False, required=True)
    masks = _frame_sources(path / "masks", names, "masks", grey=True, required=False) \
        if (path / "masks").is_dir() else {}
    backgrounds = {n: p for n in names for p in [path / "background" / f"{n}.png"]
                   if p.is_file()}
    first = int(settings.get("first_frame", 0))
    if "n_frames" in settings:
        n_frames = int(settings["n_frames"])
    else:
        n_frames = _frames_seen_twice(frames, first)
    rate = fps if fps is not None else settings.get("fps")
    if rate is None or not math.isfinite(float(rate)) or float(rate) <= 0:
        raise InputError(f"{path / 'session.toml'}: fps must be a positive number, got {rate}")
    if n_frames <= 0:
        raise InputError(f"{path}: the session has no frames")
    truth = path / "truth.npz"
    return Session(path, rig, float(rate), n_frames, first, frames, masks, backgrounds,
                   dict(settings.get("subject", {})), truth if truth.is_file() else None)


def _load_bodytrack(path: Path, fps: float | None) -> Session:
    rig = read_bodytrack_calibration(path / "CALIB")
    frames, masks = {}, {}
    for camera in rig:
        number = camera.name.removeprefix("CAM")
        if not (path / f"CAM{number}").is_dir():
            raise InputError(f"{path}: no CAM{number}/ folder for {camera.name}")
        frames[camera.name] = ImageSequence(path / f"CAM{number}", grey=True)
        if (path / f"FG{number}").is_dir():
            masks[camera.name] = ImageSequence(path / f"FG{number}", grey=True)
    numbers = sorted(set.intersection(*(set(s.numbers) for s in frames.values())))
    if not numbers:
        raise InputError(f"{path}: the CAM folders share no frame")
    return Session(path, rig, fps or BODYTRACK_FPS, len(numbers), numbers[0], frames, masks)


def write_session_toml(path: Path, fps: float, n_frames: int, cameras: list[str],
                       first_frame: int = 0, subject: dict | None = None) -> Path:
    """Write a session's ``session.toml``, atomically."""
    import tomli_w

    document = {"fps": float(fps), "first_frame": int(first_frame), "n_frames": int(n_frames),
                "cameras": list(cameras), "subject": dict(subject or {})}
    with atomic_output(path) as temporary, open(temporary, "wb") as stream:
        tomli_w.dump(document, stream)
    return path
