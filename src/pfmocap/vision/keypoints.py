"""2D body keypoints of a session's frames: detected, stored in ``keypoints.npz``, read.

The detector is the person segmenter's landmark model (:mod:`pfmocap.vision.segmenter`,
MediaPipe's BlazePose, 33 landmarks with a visibility each), so masks made by the
segmenter bring their keypoints for free. A session's ``keypoints.npz`` holds

* ``points`` (F, C, 33, 3) float32: x, y (full-resolution pixels) and visibility (0–1) of
  each landmark, NaN and 0 where a camera found nobody;
* ``frames`` (F,): the session frame numbers (from 0) they belong to;
* ``cameras`` (C,): the camera names, in the session's order;
* ``detector``: what found them.

:data:`JOINT_LANDMARKS` says which landmark stands for which joint of the standard
skeleton (MediaPipe's left is the subject's left, as the skeleton's ``l_``).
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.files import atomic_output, read_npz

N_LANDMARKS = 33
FILE_NAME = "keypoints.npz"
DETECTOR = "mediapipe-blazepose-full-0.10.14"
#: BlazePose landmark → standard-skeleton joint. The head's and hands' extra landmarks
#: have no joint of the skeleton near them and are not used.
JOINT_LANDMARKS = {
    "l_shoulder": 11, "r_shoulder": 12, "l_elbow": 13, "r_elbow": 14, "l_wrist": 15,
    "r_wrist": 16, "l_hip": 23, "r_hip": 24, "l_knee": 25, "r_knee": 26, "l_ankle": 27,
    "r_ankle": 28,
}
#: the feet's landmarks (heels, toe tips): name → (the joint they ride on, landmark). Each
#: sits at a learnt offset from its joint, the toe, in the frame of the toe's parent — the
#: foot, so they tell its pitch and turn (the keypoint term uses them on request: they
#: did not pay on the benchmark; the triangulation check reports them).
FOOT_SITES = {"l_heel": ("l_toe", 29), "r_heel": ("r_toe", 30), "l_toe_tip": ("l_toe", 31),
              "r_toe_tip": ("r_toe", 32)}


def landmark_sites(feet: bool = True) -> dict[str, tuple[str, int]]:
    """Every landmark the keypoint term compares: name → (joint, BlazePose landmark): the
    joints' own (:data:`JOINT_LANDMARKS`, named as their joint) and, with ``feet``, the
    feet's (:data:`FOOT_SITES`)."""
    sites = {joint: (joint, landmark) for joint, landmark in JOINT_LANDMARKS.items()}
    return {**sites, **FOOT_SITES} if feet else sites


@dataclass
class SessionKeypoints:
    """A session's 2D keypoints (see the module's docstring)."""

    points: np.ndarray
    frames: np.ndarray
    cameras: list[str]
    detector: str = DETECTOR

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=np.float32)
        self.frames = np.asarray(self.frames, dtype=np.int64)
        if self.points.ndim != 4 or self.points.shape[1:] != (len(self.cameras),
                                                               N_LANDMARKS, 3):
            raise InputError(f"keypoints must be (frames, {len(self.cameras)} cameras, "
                             f"{N_LANDMARKS}, 3), got {self.points.shape}")
        if len(self.frames) != len(self.points):
            raise InputError(f"{len(self.frames)} frame numbers for {len(self.points)} frames "
                             "of keypoints")
        self._row = {int(t): k for k, t in enumerate(self.frames)}

    def at(self, t: int) -> np.ndarray | None:
        """Frame ``t``'s landmarks (C, 33, 3), or None where it has none."""
        row = self._row.get(int(t))
        return None if row is None else self.points[row]

    def write(self, path: str | os.PathLike) -> Path:
        """Write ``keypoints.npz`` atomically."""
        path = Path(path)
        with atomic_output(path) as temporary:
            with open(temporary, "wb") as handle:
                np.savez_compressed(handle, points=self.points, frames=self.frames,
                                    cameras=np.array(self.cameras), detector=self.detector)
        return path


#: a keypoint counts as seen from this visibility up (the keypoint term's own threshold)
SEEN = 0.5
#: where the detector puts each joint's landmark (tools/learn_landmark_offsets.py)
OFFSETS_FILE = Path(__file__).parent / "data" / "landmark_offsets.json"


@functools.cache
def landmark_offsets() -> dict[str, np.ndarray]:
    """Landmark (a joint's, or a :data:`FOOT_SITES` name) → the offset (3,) in metres of
    the detector's landmark from its joint, in the frame of the joint's parent (the bone
    ending at the joint), whose axes at rest are the world's (T-pose, z up, facing −y):
    the median over synthetic renders with truth (``data/landmark_offsets.json``, made by
    ``tools/learn_landmark_offsets.py``). The ankles' landmarks, for one, sit ~5 cm up the
    shin; the heels' 17 cm behind the toe joints."""
    document = json.loads(OFFSETS_FILE.read_text())
    return {joint: np.asarray(offset, dtype=float)
            for joint, offset in document["offsets"].items()}


def landmark_layout(skeleton, names: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The landmarks ``names``' (joints, or :func:`landmark_sites`' names) joint indices
    (K,), their parents' (K,) and their :func:`landmark_offsets` (K, 3) in ``skeleton``:
    what :func:`landmark_positions` needs, worked out once for a likelihood that calls it
    every batch."""
    offsets, sites = landmark_offsets(), landmark_sites()
    index = np.array([skeleton.joint_names.index(sites.get(n, (n,))[0]) for n in names],
                     dtype=np.int64)
    delta = np.array([offsets.get(n, np.zeros(3)) for n in names]).reshape(-1, 3)
    return index, skeleton.parents[index], delta


def landmark_positions(skeleton, transforms: np.ndarray, joints: np.ndarray,
                       names: list[str], layout=None) -> np.ndarray:
    """Where the detector would put the landmarks ``names`` (joints, or
    :func:`landmark_sites`' names): (N, K, 3), each one's joint's position plus its
    :func:`landmark_offsets` turned by the joint's parent's rotation, of
    the skeleton's world ``transforms`` (N, J, 4, 4) and ``joints`` (N, J, 3); ``layout``:
    :func:`landmark_layout`'s, if already known."""
    index, parents, delta = landmark_layout(skeleton, names) if layout is None else layout
    rotations = transforms[:, parents, :3, :3]  # (N, K, 3, 3)
    return joints[:, index] + np.einsum("nkij,kj->nki", rotations, delta)


def triangulate_joints(keypoints: SessionKeypoints, cameras, t: int, min_views: int = 3,
                       max_error: float = 0.05, which: dict[str, int] | None = None
                       ) -> dict[str, np.ndarray]:
    """:func:`triangulate_landmarks` of frame ``t``'s keypoints (none where the frame has
    none)."""
    return triangulate_landmarks(keypoints.at(t), cameras, min_views, max_error, which)


def triangulate_landmarks(seen: np.ndarray | None, cameras, min_views: int = 3,
                          max_error: float = 0.05, which: dict[str, int] | None = None
                          ) -> dict[str, np.ndarray]:
    """The landmarks ``which`` (name → landmark; default :data:`JOINT_LANDMARKS`, the
    joints') triangulated from one frame's keypoints ``seen`` (C, 33, 3) in ``cameras``
    (the session's, in the keypoints' order): name → its point (3,), for those seen
    (visibility ≥ :data:`SEEN`) in ``min_views`` cameras or more that agree within
    ``max_error`` metres (:func:`pfmocap.geometry.triangulation.triangulate`)."""
    from pfmocap.geometry.triangulation import triangulate_many

    which = JOINT_LANDMARKS if which is None else which
    if seen is None:
        return {}
    landmarks = list(which.values())
    joints = seen[:, landmarks].transpose(1, 0, 2)  # (K, C, 3)
    pixels = np.where((joints[..., 2] >= SEEN)[..., None], joints[..., :2], np.nan)
    points, kept = triangulate_many(cameras, pixels.astype(float), min_views=min_views,
                                    max_error=max_error)
    return {name: points[k] for k, name in enumerate(which)
            if kept[k].sum() >= min_views}


#: a joint's detection more than this far (m, at its depth) from where the other cameras'
#: detections put it disagrees with them (:func:`agreeing_keypoints`)
DISAGREEMENT = 0.10
#: a joint's confident detection that no other camera backs up, this far (m, at its depth)
#: from where the other cameras' guesses (of any visibility) agree it is, is unseen
LONE_DISAGREEMENT = 0.25


def agreeing_keypoints(seen: np.ndarray | None, cameras, max_error: float = DISAGREEMENT,
                       min_views: int = 3) -> np.ndarray | None:
    """One frame's keypoints (C, 33, 3) with the detections that disagree with the other
    cameras' unseen (visibility 0): a joint's landmark that the view-dropping triangulation
    of ``min_views`` or more agreeing views leaves out (more than ``max_error`` metres off
    at its depth), and every landmark of a camera whose detection disagrees for more than
    half of the joints it could be judged on — the detector found something else there
    (on the demo footage, cam02 in 25 of 100 frames). A joint seen by fewer than
    ``min_views`` cameras is judged by the detector's guesses in the others, whatever their
    visibility: where ``min_views`` of those agree (within ``max_error``), a confident
    detection LONE_DISAGREEMENT or more from their point is unseen. (On a synthetic session
    of CMU 131_01 the detector put a left wrist, with visibility 0.9, 50 px up the forearm
    in one camera for 45 frames, seen by no other; the tracker followed it. The guesses
    of the other three, at visibility 0.02–0.3, agreed where the wrist was; the rule left
    out 43 of that session's 433 lone detections, all more than 25 px from the true
    joint, and on 131_03 2 of 196, both within 25 px.) Where then no camera sees a joint,
    the guesses of ``min_views`` or more cameras that agree (within ``max_error``) count as
    seen, at visibility SEEN: the same session's left wrist, in front of the body and
    seen by nobody for 34 frames, had its guesses agree 91 mm (median) from it while the
    tracker, without them, was 300 mm off (the other twenty benchmark takes and the demo
    footage have no joint that no camera sees)."""
    if seen is None or len(cameras) < min_views:
        return seen
    from pfmocap.geometry.triangulation import triangulate_many

    landmarks = list(JOINT_LANDMARKS.values())
    joints = seen[:, landmarks].transpose(1, 0, 2)  # (K, C, 3)
    visible = joints[..., 2] >= SEEN
    pixels = np.where(visible[..., None], joints[..., :2], np.nan).astype(float)
    _, kept = triangulate_many(cameras, pixels, min_views=min_views, max_error=max_error)
    judged = kept.sum(axis=1) >= min_views  # (K,)
    dropped = visible & ~kept & judged[:, None]  # (K, C)
    lone = _lone_disagreeing(joints, visible & ~judged[:, None], cameras, max_error,
                             min_views)
    astray = dropped.sum(axis=0) > 0.5 * (visible & judged[:, None]).sum(axis=0)  # (C,)
    unseen = dropped | lone | (visible & astray[None])
    guesses = ~visible & ~astray[None] & np.isfinite(joints[..., :2]).all(axis=-1)
    guessed = _agreeing_guesses(joints, visible & ~unseen, guesses, cameras, max_error,
                                min_views)
    if not unseen.any() and not guessed.any():
        return seen
    out = seen.copy()
    for c in range(len(cameras)):
        out[c, np.array(landmarks)[unseen[:, c]], 2] = 0.0
        out[c, np.array(landmarks)[guessed[:, c]], 2] = SEEN
        if astray[c]:
            out[c, :, 2] = 0.0
    return out


def _agreeing_guesses(joints: np.ndarray, seen: np.ndarray, guesses: np.ndarray, cameras,
                      max_error: float, min_views: int) -> np.ndarray:
    """(K, C): of the joints (K, C, 3) that no camera sees (``seen`` (K, C) none), the
    ``guesses`` (K, C) of ``min_views`` or more cameras that agree within ``max_error``."""
    from pfmocap.geometry.triangulation import triangulate_many

    out = np.zeros_like(seen)
    nobody = np.flatnonzero(~seen.any(axis=1) & (guesses.sum(axis=1) >= min_views))
    if nobody.size == 0:
        return out
    pixels = np.where(guesses[nobody, :, None], joints[nobody, :, :2], np.nan).astype(float)
    _, kept = triangulate_many(cameras, pixels, min_views=min_views, max_error=max_error)
    agreed = kept.sum(axis=1) >= min_views
    out[nobody[agreed]] = kept[agreed]
    return out


def _lone_disagreeing(joints: np.ndarray, lone: np.ndarray, cameras, max_error: float,
                      min_views: int) -> np.ndarray:
    """(K, C): which of the ``lone`` confident detections (K, C) of ``joints`` (K, C, 3)
    lie LONE_DISAGREEMENT or more from where ``min_views`` or more of the other cameras'
    detections, of any visibility, agree the joint is."""
    from pfmocap.geometry.triangulation import triangulate_many, view_errors

    out = np.zeros_like(lone)
    ks, cs = np.nonzero(lone)
    if ks.size == 0:
        return out
    others = joints[ks, :, :2].astype(float)  # (M, C, 2): each case's other cameras
    others[np.arange(ks.size), cs] = np.nan
    points, agree = triangulate_many(cameras, others, min_views=min_views,
                                     max_error=max_error)
    for k, c, point, judged in zip(ks, cs, points, agree.sum(axis=1) >= min_views,
                                   strict=True):
        if judged:
            error = view_errors([cameras[c]], point, joints[k, c:c + 1, :2].astype(float))[0]
            out[k, c] = error >= LONE_DISAGREEMENT
    return out


def read_keypoints(path: str | os.PathLike, cameras: list[str] | None = None
                   ) -> SessionKeypoints:
    """A ``keypoints.npz``; ``cameras``: the session's camera names, which it must have (the
    keypoints are returned in their order)."""
    path = Path(path)
    arrays = read_npz(path, "keypoints")
    missing = [k for k in ("points", "frames", "cameras") if k not in arrays]
    if missing:
        raise InputError(f"{path}: missing {', '.join(missing)}")
    names, points = [str(n) for n in arrays["cameras"]], arrays["points"]
    if cameras is not None:
        missing = [n for n in cameras if n not in names]
        if missing:
            raise InputError(f"{path}: has no keypoints of cameras {missing} (it has {names}; "
                             "run `pfmocap keypoints SESSION --overwrite`)")
        if points.ndim == 4 and points.shape[1] == len(names):  # the session's, its order
            points = points[:, [names.index(n) for n in cameras]]
            names = list(cameras)
    try:
        return SessionKeypoints(points, arrays["frames"], names,
                                str(arrays.get("detector", DETECTOR)))
    except InputError as error:
        raise InputError(f"{path}: {error}") from None


def empty_points(n_frames: int, n_cameras: int) -> np.ndarray:
    """Keypoints of frames where nobody was found yet: NaN positions, 0 visibility."""
    points = np.full((n_frames, n_cameras, N_LANDMARKS, 3), np.nan, dtype=np.float32)
    points[..., 2] = 0.0
    return points


def as_keypoints(landmarks: np.ndarray | None) -> np.ndarray:
    """The segmenter's landmarks (33, 4: x, y, z, visibility) as stored (33, 3)."""
    if landmarks is None:
        return empty_points(1, 1)[0, 0]
    out = np.empty((N_LANDMARKS, 3), dtype=np.float32)
    out[:, :2] = landmarks[:N_LANDMARKS, :2]
    out[:, 2] = landmarks[:N_LANDMARKS, 3]
    return out


def detect_keypoints(session, frames: range | None = None, progress: bool = True
                     ) -> SessionKeypoints:
    """Every camera's keypoints of the session's frames (all, or ``frames``), by the
    segmenter's landmark model, tracked from frame to frame in each camera; cameras side
    by side in threads."""
    from concurrent.futures import ThreadPoolExecutor

    from tqdm import tqdm

    from pfmocap.vision.segmenter import PersonSegmenter

    frames = range(session.n_frames) if frames is None else frames
    names = session.cameras.names
    segmenters = [PersonSegmenter() for _ in names]
    points = empty_points(len(frames), len(names))

    def look(c: int, t: int) -> np.ndarray:
        picture = session.picture(t, c)
        if picture is None:  # a dropped frame: no keypoints
            return np.full((N_LANDMARKS, 3), np.nan, dtype=np.float32)
        return as_keypoints(segmenters[c].segment(picture)[1])

    with ThreadPoolExecutor(max(1, min(len(names), os.cpu_count() or 1))) as pool:
        for row, t in enumerate(tqdm(frames, desc="keypoints", unit="frame",
                                     disable=not progress)):
            points[row] = np.stack(list(pool.map(look, range(len(names)), [t] * len(names))))
    return SessionKeypoints(points, np.array(list(frames)), names)
