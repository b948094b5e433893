"""Biovision hierarchy (BVH) motion files: read, pose, write.

A :class:`BvhClip` keeps the file as it is — offsets and channel values in
file units and degrees, in the file's axes — and converts only on the way out:
:meth:`BvhClip.positions` gives world positions in metres in pfmocap's z-up
world. Rotation channels compose in the order listed (``Zrotation Yrotation
Xrotation`` is R = R_z R_y R_x, about the moving axes); position channels on a
joint replace the matching components of its OFFSET.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.files import atomic_output
from pfmocap.geometry.rotations import elementary_rotation

_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
#: Candidate units (metres per file unit) for ``scale=None``, with their names.
KNOWN_UNITS = {"metres": 1.0, "centimetres": 0.01, "millimetres": 0.001, "inches": 0.0254,
               "CMU units": 0.056444}
_TYPICAL_HEIGHT = 1.7  # metres; the unit that makes the rest pose closest to this wins
#: A y-up file's axes in the z-up world: a rotation of +90° about x, (x, y, z) → (x, -z, y).
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


class BvhFormatError(InputError):
    """A BVH file that does not follow the format; the message names file and line."""


@dataclass
class BvhClip:
    """A motion clip as stored in a BVH file, with the unit and up axis to interpret it.

    ``channels[j]`` are joint j's channel names and ``motion`` (T, C) their values
    in file order (file units, degrees). ``end_sites`` are (parent joint, offset).
    """

    joint_names: list[str]
    parents: np.ndarray
    offsets: np.ndarray
    channels: list[list[str]]
    motion: np.ndarray
    frame_time: float
    scale: float
    up_axis: str = "y"
    end_sites: list[tuple[int, np.ndarray]] = field(default_factory=list)
    source: str = ""

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return self.motion.shape[0]

    @property
    def n_joints(self) -> int:
        """Number of joints J (end sites not counted)."""
        return len(self.joint_names)

    @property
    def fps(self) -> float:
        """Frames per second: 1 / the frame time, or the whole rate it rounds (CMU's
        0.0083333 s is 120 Hz, not 120.0005: else its own rate drops the last frame of a
        span) where within RATE_ROUNDING of it."""
        rate = 1.0 / self.frame_time
        whole = round(rate)
        return float(whole) if whole > 0 and abs(rate - whole) <= RATE_ROUNDING * rate \
            else rate

    def starts_with_added_rest_pose(self) -> bool:
        """Whether frame 0 is a pose added before the capture (the T-pose of the cgspeed
        conversions of CMU's clips), not the motion: the joints jump from it to frame 1 by
        over 20 cm and over 20 times the frame-to-frame motion that follows."""
        if self.n_frames < 4:
            return False
        positions = self.positions(slice(0, min(self.n_frames, 12)))
        steps = np.linalg.norm(np.diff(positions, axis=0), axis=-1).max(axis=1)
        return bool(steps[0] > 0.2 and steps[0] > 20 * np.median(steps[1:]))

    def joint_index(self, name: str) -> int:
        """Index of the joint called ``name``."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise InputError(f"{self.source or 'clip'} has no joint {name!r}") from None

    def _channel_columns(self) -> list[np.ndarray]:
        starts = np.cumsum([0] + [len(c) for c in self.channels])
        return [np.arange(starts[j], starts[j + 1]) for j in range(self.n_joints)]

    def local_transforms(self, frames: slice | np.ndarray | None = None) -> np.ndarray:
        """Joint-to-parent transforms (T, J, 4, 4) in file units and file axes."""
        motion = self.motion if frames is None else self.motion[frames]
        T = motion.shape[0]
        local = np.zeros((T, self.n_joints, 4, 4))
        local[..., 3, 3] = 1.0
        for j, columns in enumerate(self._channel_columns()):
            names = self.channels[j]
            translation = np.broadcast_to(self.offsets[j], (T, 3)).copy()
            rotation = np.broadcast_to(np.eye(3), (T, 3, 3))
            for name, column in zip(names, columns, strict=True):
                axis = "XYZ".index(name[0])
                if name.endswith("position"):
                    translation[:, axis] = motion[:, column]
                else:
                    rotation = rotation @ elementary_rotation(axis, np.deg2rad(motion[:, column]))
            local[:, j, :3, 3] = translation
            local[:, j, :3, :3] = rotation
        return local

    def world_transforms(self, frames: slice | np.ndarray | None = None) -> np.ndarray:
        """Joint-to-world transforms (T, J, 4, 4), metres, in the z-up world."""
        local = self.local_transforms(frames)
        world = np.empty_like(local)
        for j, parent in enumerate(self.parents):
            world[:, j] = local[:, j] if parent < 0 else world[:, parent] @ local[:, j]
        to_world = np.eye(4)
        to_world[:3, :3] = Y_UP_TO_Z_UP if self.up_axis == "y" else np.eye(3)
        world = to_world @ world
        world[..., :3, 3] *= self.scale
        return world

    def positions(self, frames: slice | np.ndarray | None = None,
                  include_end_sites: bool = False) -> np.ndarray:
        """World joint positions (T, J, 3) in metres, z up; end sites appended if asked."""
        world = self.world_transforms(frames)
        positions = world[..., :3, 3]
        if not include_end_sites or not self.end_sites:
            return positions
        ends = [world[:, parent, :3, :3] @ (offset * self.scale) + world[:, parent, :3, 3]
                for parent, offset in self.end_sites]
        return np.concatenate([positions, np.stack(ends, axis=1)], axis=1)

    def height(self, frame: int = 0) -> float:
        """Vertical extent (m) of the joints and end sites at ``frame``."""
        z = self.positions(slice(frame, frame + 1), include_end_sites=True)[0, :, 2]
        return float(z.max() - z.min())


#: a frame rate this close (relative) to a whole one is that whole one (a frame time written
#: to 5 significant digits is 4e-6 off; NTSC's 29.97 Hz is 1e-3 off 30)
RATE_ROUNDING = 1e-4
#: how deep joints may nest (the parser recurses; a human skeleton is ~10 deep)
MAX_DEPTH = 200


class _Tokens:
    """Whitespace tokens of a BVH header with their line numbers."""

    def __init__(self, text: str, source: str) -> None:
        self.items = [(token, number) for number, line in enumerate(text.splitlines(), 1)
                      for token in line.split()]
        self.position = 0
        self.source = source

    def error(self, message: str, line: int | None = None) -> BvhFormatError:
        if line is None:
            line = self.items[min(self.position, len(self.items) - 1)][1] if self.items else 1
        return BvhFormatError(f"{self.source}, line {line}: {message}")

    def next(self, what: str) -> tuple[str, int]:
        if self.position >= len(self.items):
            raise self.error(f"the file ends where {what} was expected")
        token = self.items[self.position]
        self.position += 1
        return token

    def expect(self, word: str) -> int:
        token, line = self.next(repr(word))
        if token != word:
            raise self.error(f"expected {word!r}, found {token!r}", line)
        return line

    def number(self, what: str) -> float:
        token, line = self.next(what)
        try:
            value = float(token)
        except ValueError:
            raise self.error(f"expected a number for {what}, found {token!r}", line) from None
        if not math.isfinite(value):
            raise self.error(f"expected a finite number for {what}, found {token!r}", line)
        return value


def _parse_joint(tokens: _Tokens, name: str, parent: int, clip_parts: dict,
                 depth: int = 0) -> None:
    if depth > MAX_DEPTH:
        raise tokens.error(f"joints nested more than {MAX_DEPTH} deep (a body has ~10)")
    index = len(clip_parts["names"])
    clip_parts["names"].append(name)
    clip_parts["parents"].append(parent)
    tokens.expect("{")
    tokens.expect("OFFSET")
    clip_parts["offsets"].append([tokens.number(f"the OFFSET of {name}") for _ in range(3)])
    token, line = tokens.next("CHANNELS")
    channels: list[str] = []
    if token == "CHANNELS":
        count = tokens.number(f"the channel count of {name}")
        if count != int(count) or not 0 <= count <= 6:
            raise tokens.error(f"joint {name} declares {count:g} channels (0 to 6 allowed)", line)
        for _ in range(int(count)):
            channel, channel_line = tokens.next(f"a channel of {name}")
            if channel not in _CHANNELS:
                raise tokens.error(f"unknown channel {channel!r} on joint {name}", channel_line)
            channels.append(channel)
        token, line = tokens.next("JOINT, End Site or }")
    clip_parts["channels"].append(channels)
    while token != "}":
        if token == "JOINT":
            child, _ = tokens.next("a joint name")
            _parse_joint(tokens, child, index, clip_parts, depth + 1)
        elif token == "End":
            tokens.expect("Site")
            tokens.expect("{")
            tokens.expect("OFFSET")
            offset = np.array([tokens.number(f"the end site OFFSET of {name}") for _ in range(3)])
            tokens.expect("}")
            clip_parts["end_sites"].append((index, offset))
        else:
            raise tokens.error(f"expected JOINT, End Site or '}}' in joint {name}, found {token!r}",
                               line)
        token, line = tokens.next("JOINT, End Site or }")


def infer_scale(clip: BvhClip, n_samples: int = 20) -> float:
    """The unit of :data:`KNOWN_UNITS` that makes the subject most human-sized.

    The size is the tallest vertical extent over up to ``n_samples`` frames
    spread over the clip, so a crouching first frame does not mislead it.
    """
    if clip.n_frames == 0:
        raise InputError(f"{clip.source}: a clip without frames; pass scale= to read it")
    frames = np.unique(np.linspace(0, clip.n_frames - 1, min(n_samples, clip.n_frames)).astype(int))
    unit_clip = BvhClip(clip.joint_names, clip.parents, clip.offsets, clip.channels,
                        clip.motion[frames], clip.frame_time, 1.0, clip.up_axis, clip.end_sites,
                        clip.source)
    raw = max(unit_clip.height(k) for k in range(len(frames)))
    if raw <= 0.0:
        raise InputError(f"{clip.source}: the skeleton has no height, cannot infer its unit; "
                         "pass scale=")
    return min(KNOWN_UNITS.values(), key=lambda unit: abs(np.log(raw * unit / _TYPICAL_HEIGHT)))


def read_bvh(path: str | os.PathLike, scale: float | None = None, up_axis: str = "y") -> BvhClip:
    """Read a BVH file; ``scale`` is metres per file unit (None: inferred, see ``clip.scale``)."""
    path = Path(path)
    if up_axis not in ("y", "z"):
        raise InputError(f"up_axis must be 'y' or 'z', got {up_axis!r}")
    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as error:
        raise InputError(f"cannot read BVH file {path}: {error.strerror}") from None
    source = str(path)
    motion_match = re.search(r"^[ \t]*MOTION[ \t]*\r?$", text, flags=re.M)
    if not motion_match:
        raise BvhFormatError(f"{source}: no MOTION section")
    head, motion_text = text[:motion_match.start()], text[motion_match.end():]
    tokens = _Tokens(head, source)
    tokens.expect("HIERARCHY")
    tokens.expect("ROOT")
    root, _ = tokens.next("the root joint's name")
    parts: dict = {"names": [], "parents": [], "offsets": [], "channels": [], "end_sites": []}
    _parse_joint(tokens, root, -1, parts)
    if tokens.position != len(tokens.items):
        token, line = tokens.items[tokens.position]
        raise tokens.error(f"unexpected {token!r} after the hierarchy (one ROOT per file)", line)
    motion_line = head.count("\n") + 1
    motion = _parse_motion(motion_text, source, motion_line, sum(len(c) for c in parts["channels"]))
    clip = BvhClip(joint_names=parts["names"], parents=np.array(parts["parents"]),
                   offsets=np.array(parts["offsets"], dtype=np.float64),
                   channels=parts["channels"], motion=motion[1], frame_time=motion[0],
                   scale=1.0, up_axis=up_axis, end_sites=parts["end_sites"], source=source)
    clip.scale = infer_scale(clip) if scale is None else float(scale)
    return clip


def _parse_motion(text: str, source: str, first_line: int,
                  n_channels: int) -> tuple[float, np.ndarray]:
    numbered = [(first_line + k, line) for k, line in enumerate(text.splitlines())
                if k > 0 and line.strip()]
    frames_line, frames_text = numbered[0] if numbered else (first_line + 1, "")
    frames_match = re.fullmatch(r"\s*Frames:\s*(\d+)\s*", frames_text)
    if not frames_match:
        raise BvhFormatError(f"{source}, line {frames_line}: expected 'Frames: <count>'")
    time_line, time_text = numbered[1] if len(numbered) > 1 else (frames_line + 1, "")
    time_match = re.fullmatch(r"\s*Frame\s+Time:\s*(\S+)\s*", time_text)
    try:
        frame_time = float(time_match.group(1)) if time_match else 0.0
    except ValueError:
        frame_time = 0.0
    if not 0 < frame_time < math.inf:
        raise BvhFormatError(
            f"{source}, line {time_line}: expected 'Frame Time: <seconds>' above 0")
    n_frames = int(frames_match.group(1))
    rows = numbered[2:]
    if len(rows) < n_frames:
        raise BvhFormatError(f"{source}: the header says {n_frames} frames but the file has "
                             f"{len(rows)}")
    rows = rows[:n_frames]
    try:
        values = np.array(" ".join(row for _, row in rows).split(), dtype=np.float64)
    except ValueError:
        values = None
    if values is None or values.size != n_frames * n_channels:
        for frame, (number, row) in enumerate(rows):
            fields = row.split()
            if len(fields) != n_channels:
                raise BvhFormatError(
                    f"{source}, line {number}: frame {frame} has {len(fields)} values, the "
                    f"hierarchy declares {n_channels} channels")
            try:
                [float(v) for v in fields]
            except ValueError:
                raise BvhFormatError(f"{source}, line {number}: frame {frame} has a value that "
                                     "is not a number") from None
    values = values.reshape(n_frames, n_channels)
    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    if bad.size:
        raise BvhFormatError(f"{source}, line {rows[bad[0]][0]}: frame {bad[0]} has a value that "
                             "is not finite")
    return frame_time, values


def _format_joint(clip: BvhClip, j: int, depth: int, out: list[str]) -> None:
    pad = "\t" * depth
    keyword = "ROOT" if clip.parents[j] < 0 else "JOINT"
    out.append(f"{pad}{keyword} {clip.joint_names[j]}")
    out.append(f"{pad}{{")
    out.append(f"{pad}\tOFFSET " + " ".join(f"{v:.6f}" for v in clip.offsets[j]))
    if clip.channels[j]:
        out.append(f"{pad}\tCHANNELS {len(clip.channels[j])} " + " ".join(clip.channels[j]))
    for child in np.flatnonzero(clip.parents == j):
        _format_joint(clip, int(child), depth + 1, out)
    for parent, offset in clip.end_sites:
        if parent == j:
            out += [f"{pad}\tEnd Site", f"{pad}\t{{",
                    f"{pad}\t\tOFFSET " + " ".join(f"{v:.6f}" for v in offset), f"{pad}\t}}"]
    out.append(f"{pad}}}")


def _depth_first(parents: np.ndarray) -> list[int]:
    order: list[int] = []
    stack = [int(j) for j in np.flatnonzero(parents < 0)][::-1]
    while stack:
        j = stack.pop()
        order.append(j)
        stack += [int(c) for c in np.flatnonzero(parents == j)][::-1]
    return order


def write_bvh(clip: BvhClip, path: str | os.PathLike) -> Path:
    """Write ``clip`` as BVH (file units, its own axes), atomically: temp file, then rename."""
    path = Path(path)
    roots = np.flatnonzero(clip.parents < 0)
    if roots.size != 1:
        raise InputError(f"a BVH file holds one root joint; the clip has {roots.size}")
    if _depth_first(clip.parents) != list(range(clip.n_joints)):
        raise InputError("write_bvh needs the joints in depth-first order (as BVH files list "
                         "them), so that the motion columns follow the hierarchy")
    lines = ["HIERARCHY"]
    _format_joint(clip, int(roots[0]), 0, lines)
    lines += ["MOTION", f"Frames: {clip.n_frames}", f"Frame Time: {clip.frame_time:.7g}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in clip.motion]
    with atomic_output(path) as temporary:
        temporary.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
