"""Every reader of user input, with its seed inputs (from the real data, or written as the
programs that make them do), how to damage them, how to read a damaged copy, and what a
successful read must not hold (NaN where numbers are promised)."""

from __future__ import annotations

import pickle
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pfmocap.geometry.rigs import ring_rig
from pfmocap.io.bvh import read_bvh
from pfmocap.io.calibration import (
    read_bodytrack_camera,
    read_calibration_toml,
    read_easymocap,
    write_calibration_toml,
)
from pfmocap.io.caliscope import read_caliscope
from pfmocap.io.opencap import read_opencap_camera
from pfmocap.io.qualisys import read_qualisys
from pfmocap.io.results import read_result, write_result
from pfmocap.io.session import load_session, write_session_toml
from pfmocap.io.subject import read_subject, write_subject
from pfmocap.io.vicon import read_vicon
from pfmocap.tracking.init import InitialisationResult
from pfmocap.tracking.tracker import TrackResult, TrackState
from pfmocap.vision.keypoints import SessionKeypoints, read_keypoints

from ..conftest import SHARED_DATA
from ..io.test_calibration import write_easymocap
from ..io.test_calibration_formats import CALISCOPE_CONFIG, opencap_parameters, vicon_xcp
from .mutate import damaged_bytes, damaged_json, damaged_npz, damaged_text, npz_bytes

HERE = Path(__file__).resolve().parents[1] / "data" / "calibration"
SIZE = (64, 48)  # the tiny session's pictures
CAMERAS = ["cam1", "cam2"]


@dataclass
class Target:
    """One reader: ``seeds(folder)`` → seed inputs, ``mutate(data, rng)``, ``read(folder,
    data)`` → what the reader returns for ``data``, and ``finite(result)`` → whether the
    numbers it promises are all finite."""

    name: str
    seeds: Callable[[Path], list[bytes]]
    mutate: Callable[[bytes, np.random.Generator], bytes]
    read: Callable[[Path, bytes], object]
    finite: Callable[[object], bool]


def _all_finite(*arrays) -> bool:
    return all(np.isfinite(np.asarray(a, dtype=float)).all() for a in arrays)


def _rig_finite(rig) -> bool:
    return all(_all_finite(c.K, c.R, c.t, c.distortion, c.size) for c in rig)


def _write(folder: Path, name: str, data: bytes) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


# BVH -----------------------------------------------------------------------------------------
def _short_bvh(path: Path, frames: int = 4) -> bytes:
    """A real clip's hierarchy with its first ``frames`` frames."""
    text = path.read_text()
    head, motion = text.split("MOTION", 1)
    lines = motion.strip().splitlines()
    body = lines[2:2 + frames]
    rate = next(line for line in lines[:3] if line.startswith("Frame Time"))
    return (head + f"MOTION\nFrames: {frames}\n{rate}\n" + "\n".join(body) + "\n").encode()


def _bvh_seeds(folder: Path) -> list[bytes]:
    return [_short_bvh(SHARED_DATA / "mocap" / name) for name in ("131_01.bvh", "01_01.bvh")]


def _read_bvh(folder: Path, data: bytes):
    return read_bvh(_write(folder, "clip.bvh", data))


def _bvh_finite(clip) -> bool:
    return _all_finite(clip.offsets, clip.motion, clip.positions()) and clip.fps > 0


# calibrations --------------------------------------------------------------------------------
def _toml_seeds(folder: Path) -> list[bytes]:
    written = write_calibration_toml(ring_rig(3, size=(640, 480)), folder / "seed.toml")
    return [written.read_bytes(), (HERE / "pose2sim_demo_qualisys.toml").read_bytes()]


def _easymocap_seeds(folder: Path) -> list[bytes]:
    write_easymocap(folder, ring_rig(3, size=(640, 480)))
    return [(folder / "intri.yml").read_bytes() + b"\0" + (folder / "extri.yml").read_bytes()]


def _read_easymocap(folder: Path, data: bytes):
    intri, _, extri = data.partition(b"\0")
    _write(folder, "extri.yml", extri)
    return read_easymocap(_write(folder, "intri.yml", intri))


def _read_opencap(folder: Path, data: bytes):
    return [read_opencap_camera(_write(folder, "cameraIntrinsicsExtrinsics.pickle", data))]


def _read_bodytrack(folder: Path, data: bytes):
    return [read_bodytrack_camera(_write(folder, "Camera1.cal", data))]


# the tiny session: two 64 × 48 cameras, two frames ----------------------------------------
def tiny_session(folder: Path) -> Path:
    """A session folder of two cameras and two frames of pictures and masks."""
    session = folder / "session"
    if session.exists():
        return session
    session.mkdir(parents=True)
    write_calibration_toml(ring_rig(2, size=SIZE), session / "calibration.toml")
    write_session_toml(session / "session.toml", 30.0, 2, CAMERAS, subject={"source": "fuzz"})
    picture = np.random.default_rng(0).integers(0, 256, (SIZE[1], SIZE[0], 3), dtype=np.uint8)
    for name in CAMERAS:
        for sub, image in (("frames", picture), ("masks", (picture[..., 0] > 127) * 255)):
            (session / sub / name).mkdir(parents=True)
            for t in range(2):
                cv2.imwrite(str(session / sub / name / f"{t:06d}.png"), image.astype(np.uint8))
    return session


def _session_file(name: str) -> Callable[[Path], list[bytes]]:
    return lambda folder: [(tiny_session(folder) / name).read_bytes()]


def _read_session_toml(folder: Path, data: bytes):
    session = tiny_session(folder)
    _write(session, "session.toml", data)
    return load_session(session)


def _session_finite(session) -> bool:
    return (np.isfinite(session.fps) and session.fps > 0 and session.n_frames > 0
            and _rig_finite(session.cameras))


def _truth_seeds(folder: Path) -> list[bytes]:
    generator = np.random.default_rng(1)
    return [npz_bytes(joint_names=np.array(["pelvis", "head"]),
                      positions=generator.random((2, 2, 3)), states=generator.random((2, 43)),
                      shape=generator.random(10))]


def _read_truth(folder: Path, data: bytes):
    session = tiny_session(folder)
    _write(session, "truth.npz", data)
    try:
        return load_session(session).truth
    finally:
        (session / "truth.npz").unlink()


def _truth_finite(truth) -> bool:
    return _all_finite(truth["positions"], truth["states"], truth["shape"])


def _picture_seeds(folder: Path) -> list[bytes]:
    picture = cv2.imread(str(tiny_session(folder) / "frames" / "cam1" / "000000.png"))
    deep = (picture.astype(np.uint16) * 257)
    return [cv2.imencode(".png", picture)[1].tobytes(), cv2.imencode(".png", deep)[1].tobytes(),
            cv2.imencode(".jpg", picture)[1].tobytes()]


def _read_picture(folder: Path, data: bytes):
    session = tiny_session(folder)
    path = session / "frames" / "cam1" / "000001.png"
    original = path.read_bytes()
    path.write_bytes(data)
    try:
        return load_session(session).frame(1, "cam1")
    finally:
        path.write_bytes(original)


def _video_seeds(folder: Path) -> list[bytes]:
    path = folder / "seed.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30, SIZE)
    for k in range(4):
        writer.write(np.full((SIZE[1], SIZE[0], 3), 40 * k, np.uint8))
    writer.release()
    return [path.read_bytes()]


def _read_video(folder: Path, data: bytes):
    session = folder / "video-session"
    if not session.exists():
        shutil.copytree(tiny_session(folder), session)
        shutil.rmtree(session / "frames" / "cam1")
        (session / "masks").rename(session / "unused-masks")
    _write(session / "frames", "cam1.mp4", data)
    loaded = load_session(session)
    return [loaded.picture(t, "cam1") for t in range(loaded.n_frames)]


# what pfmocap writes: subjects, results, keypoints, checkpoints ---------------------------
def _subject_seeds(folder: Path) -> list[bytes]:
    subject = InitialisationResult("pca", np.zeros(10), {"height_m": 1.75}, np.zeros(43),
                                   {0: np.zeros(43)}, 12.0)
    return [write_subject(subject, folder / "subject.json").read_bytes()]


def _read_subject(folder: Path, data: bytes):
    return read_subject(_write(folder, "subject.json", data))


def _subject_finite(subject) -> bool:
    return _all_finite(subject.shape, subject.initial_state,
                       *subject.frame_states.values())


def result_folder(folder: Path) -> Path:
    result = folder / "result"
    if not result.exists():
        generator = np.random.default_rng(2)
        states = generator.random((3, 43))
        joints = generator.random((3, 2, 3))
        write_result(result, TrackResult(frames=np.arange(3), states=states, best=states,
                                         joints=joints, log_likelihood=-generator.random(3),
                                         ess=np.full(3, 40.0), spread_mm=np.ones((3, 2)),
                                         extra={"cameras_seen": np.ones((3, 2), bool),
                                                "camera_iou": np.full((3, 2), 0.8)}),
                     np.zeros(10), ["pelvis", "head"], "pca",
                     {"fps": 30.0, "camera_notes": ["cam2 has no picture of 1 frame (1)"]})
    return result


def _result_file(name: str) -> Callable[[Path], list[bytes]]:
    return lambda folder: [(result_folder(folder) / name).read_bytes()]


def _read_result_file(name: str) -> Callable[[Path, bytes], object]:
    originals: dict[Path, bytes] = {}  # the result's own files, read once

    def read(folder: Path, data: bytes):
        result = result_folder(folder)
        for file in ("tracking.npz", "settings.json"):
            if result / file not in originals:
                originals[result / file] = (result / file).read_bytes()
        (result / name).write_bytes(data)
        try:
            return read_result(result)
        finally:
            (result / name).write_bytes(originals[result / name])

    return read


def _result_finite(saved) -> bool:
    fps = saved.settings.get("fps")
    fps = 30.0 if fps is None else fps  # (no fps: none was said)
    return _all_finite(saved.arrays["states"], saved.arrays["joints"], saved.arrays["frames"],
                       saved.arrays["shape"], fps) and fps > 0


def _keypoint_seeds(folder: Path) -> list[bytes]:
    points = np.random.default_rng(3).random((2, 2, 33, 3)).astype(np.float32)
    points[0, 1, :5] = np.nan  # unseen landmarks are NaN
    path = SessionKeypoints(points, np.arange(2), CAMERAS).write(folder / "keypoints.npz")
    return [Path(path).read_bytes()]


def _read_keypoints(folder: Path, data: bytes):
    return read_keypoints(_write(folder, "keypoints.npz", data), CAMERAS)


def _keypoints_finite(found) -> bool:  # NaN marks an unseen landmark; frames must be finite
    return _all_finite(found.frames)


def _checkpoint_seeds(folder: Path) -> list[bytes]:
    generator = np.random.default_rng(4)
    state = TrackState(done=2, particles=generator.random((20, 43)),
                       last_good=generator.random(43), previous_best=generator.random(43),
                       history=[-3.0, -2.5], outputs={"states": [generator.random(43)] * 2},
                       rng=np.random.default_rng(5))
    return [Path(state.save(folder / "checkpoint.npz")).read_bytes()]


def _read_checkpoint(folder: Path, data: bytes):
    return TrackState.load(_write(folder, "checkpoint.npz", data))


def _checkpoint_finite(state) -> bool:
    return _all_finite(state.particles, state.last_good)


def _bytes(path: Path) -> Callable[[Path], list[bytes]]:
    return lambda folder: [path.read_bytes()]


TARGETS = [
    Target("bvh", _bvh_seeds, damaged_text, _read_bvh, _bvh_finite),
    Target("calibration.toml", _toml_seeds, damaged_text,
           lambda f, d: read_calibration_toml(_write(f, "calibration.toml", d)), _rig_finite),
    Target("qualisys .qca.txt", _bytes(HERE / "pose2sim_demo.qca.txt"), damaged_text,
           lambda f, d: read_qualisys(_write(f, "calib.qca.txt", d)), _rig_finite),
    Target("vicon .xcp", lambda f: [vicon_xcp().encode()], damaged_text,
           lambda f, d: read_vicon(_write(f, "calib.xcp", d)), _rig_finite),
    Target("opencap .pickle", lambda f: [pickle.dumps(opencap_parameters())], damaged_bytes,
           _read_opencap, _rig_finite),
    Target("caliscope config.toml", lambda f: [CALISCOPE_CONFIG.encode()], damaged_text,
           lambda f, d: read_caliscope(_write(f, "config.toml", d)), _rig_finite),
    Target("easymocap intri/extri.yml", _easymocap_seeds, damaged_text, _read_easymocap,
           _rig_finite),
    Target("bodytrack .cal", _bytes(SHARED_DATA / "bodytrack" / "sequenceB_1" / "CALIB" /
                                    "Camera1.cal"), damaged_text, _read_bodytrack, _rig_finite),
    Target("session.toml", _session_file("session.toml"), damaged_text, _read_session_toml,
           _session_finite),
    Target("truth.npz", _truth_seeds, damaged_npz, _read_truth, _truth_finite),
    Target("picture frames", _picture_seeds, damaged_bytes, _read_picture,
           lambda image: image.dtype == np.uint8),
    Target("video frames", _video_seeds, damaged_bytes, _read_video,
           lambda images: all(i is None or i.dtype == np.uint8 for i in images)),
    Target("subject.json", _subject_seeds, damaged_json, _read_subject, _subject_finite),
    Target("result tracking.npz", _result_file("tracking.npz"), damaged_npz,
           _read_result_file("tracking.npz"), _result_finite),
    Target("result settings.json", _result_file("settings.json"), damaged_json,
           _read_result_file("settings.json"), _result_finite),
    Target("keypoints.npz", _keypoint_seeds, damaged_npz, _read_keypoints, _keypoints_finite),
    Target("checkpoint.npz", _checkpoint_seeds, damaged_npz, _read_checkpoint,
           _checkpoint_finite),
]
