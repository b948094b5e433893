"""Foreground masks of a session's frames, written into its ``masks/`` folder.

Methods (:data:`MASK_METHODS`):

* ``"segmenter"`` (the default): the learned person segmenter
  (:mod:`pfmocap.vision.segmenter`, MediaPipe's BlazePose run offline), its probability
  above one half;
* ``"combined"``: the segmenter decides what is inside and outside the person; in a band
  round its outline, where its mask is soft (it is computed at 256 × 256 for the whole
  body), the colour model decides, wherever the plate is known. On Pose2Sim's demo it
  loses to the segmenter alone (skin against a cream wall, dark shorts against the
  treadmill: the colour model erodes the outline; README, "Your own recording");
* ``"background"``: colour background subtraction (:mod:`pfmocap.vision.foreground`)
  against the session's own plates, or a plate estimated from the recording itself
  (:mod:`pfmocap.vision.background`: each pixel's median over the frames where the
  segmenter does not see the subject).

Whatever the method, each mask is cleaned (:func:`pfmocap.vision.foreground.clean_mask`)
and the cameras are made to agree (:mod:`pfmocap.vision.hull`): parts of a mask that the
other cameras' masks do not back up — a bystander seen by two cameras, a ghost — are
dropped, and a camera whose segmenter followed someone else is segmented again inside
the hull's projection.
"""

from __future__ import annotations

import os
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pfmocap.errors import InputError
from pfmocap.vision.background import estimate_background
from pfmocap.vision.foreground import (
    SubtractionSettings,
    changed_pixels,
    clean_mask,
    subtract_background,
)
from pfmocap.vision.hull import hull_silhouettes, occupied, reduce_mask, voxel_grid
from pfmocap.vision.keypoints import FILE_NAME as KEYPOINTS_FILE
from pfmocap.vision.keypoints import SessionKeypoints, as_keypoints, empty_points

MASK_METHODS = ("segmenter", "combined", "background")
#: frames sampled from each camera to estimate its plate
PLATE_SAMPLES = 16
#: half-width (px, full resolution) of the band round the segmenter's outline where the
#: colour model decides
BAND = 6
#: a mask part is kept when at least this fraction of it (reduced) lies in the hull
HULL_AGREEMENT = 0.3
#: a camera whose mask overlaps the hull's projection less than this is segmented again
HULL_LOST = 0.3
CLEANING = SubtractionSettings(opening=3, closing=7, min_area=400, max_hole=400)
RAW = SubtractionSettings(opening=0, closing=0, min_area=0, max_hole=0)  # no clean-up


@dataclass
class MaskReport:
    """What :func:`make_masks` did: per camera, the masks' mean area fraction, the plate's
    known fraction, how many parts the hull dropped and re-segmentations, the frames it
    has no picture of (``dropped``: no mask written); the time."""

    method: str
    n_frames: int
    cameras: list[str]
    area: dict[str, float] = field(default_factory=dict)
    plate_known: dict[str, float] = field(default_factory=dict)
    dropped_parts: dict[str, int] = field(default_factory=dict)
    resegmented: dict[str, int] = field(default_factory=dict)
    empty: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, list[int]] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def frames_per_second(self) -> float:
        """Camera frames a second."""
        return self.n_frames * len(self.cameras) / self.seconds if self.seconds else 0.0


def _band(mask: np.ndarray, width: int) -> np.ndarray:
    """The pixels within ``width`` (chessboard distance) of the mask's outline."""
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * width + 1,) * 2)
    m = mask.astype(np.uint8)
    return (cv2.dilate(m, kernel) > 0) & ~(cv2.erode(m, kernel) > 0)


def support_box(mask: np.ndarray, margin: int) -> tuple[slice, slice] | None:
    """The rows and columns round a mask's pixels, ``margin`` more each way (None: empty)."""
    rows = np.flatnonzero(mask.any(axis=1))
    if not len(rows):
        return None
    columns = np.flatnonzero(mask.any(axis=0))
    height, width = mask.shape
    return (slice(max(rows[0] - margin, 0), min(rows[-1] + margin + 1, height)),
            slice(max(columns[0] - margin, 0), min(columns[-1] + margin + 1, width)))


def combine(probability: np.ndarray, frame: np.ndarray, plate: np.ndarray | None,
            known: np.ndarray | None, band: int = BAND) -> np.ndarray:
    """The segmenter's mask with its outline band decided by the colour model where the
    plate is known, cleaned (see the module's docstring); the work is done in the box
    round the person alone."""
    inside = probability > 0.5
    box = support_box(inside, 2 * band + CLEANING.closing + 8)
    if box is None:
        return inside
    out = np.zeros_like(inside)
    part = inside[box]
    if plate is not None:
        decided = _band(part, band) & known[box]
        part = part.copy()
        part[decided] = changed_pixels(frame[box][decided], plate[box][decided],
                                       colour=frame.ndim == 3)
    out[box] = _clean(part)
    return out


def _components(mask: np.ndarray) -> tuple[int, np.ndarray]:
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    return count, labels


def keep_agreed(mask: np.ndarray, hull: np.ndarray, reduced: np.ndarray | None = None
                ) -> tuple[np.ndarray, int]:
    """The mask's parts that lie at least :data:`HULL_AGREEMENT` in the hull's projection
    (``hull`` at the reduced scale), and how many parts were dropped. ``reduced``: the
    mask at that scale (:func:`pfmocap.vision.hull.reduce_mask`); where it lies wholly in
    the hull, as it mostly does, there is nothing to drop."""
    if reduced is None:
        reduced = reduce_mask(mask, hull.shape)
    if not (reduced & ~hull).any():
        return mask, 0
    box = support_box(mask, 1)
    count, labels = _components(mask[box])
    if count <= 1:
        return mask, 0
    scale_y = hull.shape[0] / mask.shape[0]
    scale_x = hull.shape[1] / mask.shape[1]
    rows = np.minimum((np.arange(box[0].start, box[0].stop) * scale_y).astype(int),
                      hull.shape[0] - 1)
    columns = np.minimum((np.arange(box[1].start, box[1].stop) * scale_x).astype(int),
                         hull.shape[1] - 1)
    in_hull = hull[np.ix_(rows, columns)]
    area = np.bincount(labels.ravel(), minlength=count)
    agreed = np.bincount(labels.ravel(), weights=in_hull.ravel(), minlength=count)
    keep = agreed >= HULL_AGREEMENT * np.maximum(area, 1)
    keep[0] = False
    out = np.zeros_like(mask)
    out[box] = keep[labels]
    return out, int((~keep[1:]).sum())


def _box_of(hull: np.ndarray, shape: tuple[int, int]) -> tuple[float, float, float, float]:
    rows, columns = np.flatnonzero(hull.any(axis=1)), np.flatnonzero(hull.any(axis=0))
    sy, sx = shape[0] / hull.shape[0], shape[1] / hull.shape[1]
    return (columns[0] * sx, rows[0] * sy, (columns[-1] + 1) * sx, (rows[-1] + 1) * sy)


def _plates(session, method: str, progress) -> list:
    """Each camera's plate (the session's own, or estimated) and where it is known."""
    if method == "segmenter":  # needs no plate
        return [(None, None, None)] * len(session.cameras)
    plates, sampler = [], None
    samples = np.unique(np.linspace(0, session.n_frames - 1,
                                    min(PLATE_SAMPLES, session.n_frames)).round().astype(int))
    for c, camera in enumerate(session.cameras):
        own = session.background(c)
        if own is not None:
            plates.append((own, np.ones(own.shape[:2], dtype=bool), 1.0))
            continue
        frames = [f for t in samples for f in [session.picture(int(t), c)] if f is not None]
        # the subject left out of the estimate where the segmenter sees him (else a
        # subject who stands still leaves his ghost in the plate)
        if sampler is None:
            from pfmocap.vision.segmenter import PersonSegmenter

            sampler = PersonSegmenter(track=False)  # one for every camera: no tracking
        foreground = [sampler.segment(f)[0] > 0.2 for f in frames]
        estimate = estimate_background(frames, foreground)
        plates.append((estimate.plate, estimate.known, estimate.known_fraction))
        if progress is not None:
            progress.set_postfix_str(f"plate {camera.name}: {estimate.known_fraction:.0%} "
                                     "known")
    return plates


def make_masks(session, method: str = "segmenter", overwrite: bool = False,
               progress: bool = True, frames: range | None = None) -> MaskReport:
    """Write ``masks/<camera>/NNNNNN.png`` (0/255) for the session's frames (all, or
    ``frames``) by ``method`` (see the module's docstring), and with the segmenter its 2D
    keypoints, ``keypoints.npz`` (:mod:`pfmocap.vision.keypoints`); returns what was done."""
    from tqdm import tqdm

    if method not in MASK_METHODS:
        raise InputError(f"unknown mask method {method!r}; choose one of "
                         f"{', '.join(MASK_METHODS)}")
    folder = Path(session.path) / "masks"
    if folder.exists() and not overwrite:
        raise InputError(f"{folder} already exists (pass --overwrite to make the masks again)")
    frames = range(session.n_frames) if frames is None else frames
    names = session.cameras.names
    report = MaskReport(method, len(frames), names)
    start = time.perf_counter()
    bar = tqdm(total=len(frames), desc=f"masks ({method})", unit="frame", disable=not progress)
    maker = _MaskMaker(session, method, frames, folder.with_name("masks.partial"),
                       bar if progress else None)
    totals = {n: 0.0 for n in names}
    for key in ("dropped_parts", "resegmented", "empty"):
        setattr(report, key, {n: 0 for n in names})
    threads = max(1, min(len(names), os.cpu_count() or 1))
    with ThreadPoolExecutor(threads) as pool:  # cameras side by side: OpenCV and LiteRT
        for t in frames:                       # let go of the GIL
            for name, (mask, dropped, resegmented) in zip(names, maker.frame(pool, t),
                                                          strict=True):
                if mask is None:  # no picture of this frame
                    report.dropped.setdefault(name, []).append(t)
                    continue
                report.dropped_parts[name] += dropped
                report.resegmented[name] += resegmented
                report.empty[name] += int(not mask.any())
                totals[name] += mask.mean()
            bar.update(1)
    bar.close()
    hopeless = [n for n in names
                if report.empty[n] == len(frames) - len(report.dropped.get(n, []))]
    if hopeless:
        shutil.rmtree(maker.partial)
        raise InputError(f"{session.path}: no person found in any of the {len(frames)} frames "
                         f"of camera{'s' if len(hopeless) > 1 else ''} {', '.join(hopeless)} "
                         f"by the {method} method; nothing written (is the subject in view? "
                         "try another --method)")
    if folder.exists():
        shutil.rmtree(folder)
    maker.partial.rename(folder)
    if maker.keypoints is not None:  # the segmenter's landmarks, free with its masks
        SessionKeypoints(maker.keypoints, np.array(list(frames)), names).write(
            Path(session.path) / KEYPOINTS_FILE)
        session.forget_keypoints()
    report.seconds = time.perf_counter() - start
    report.area = {n: totals[n] / max(len(frames) - len(report.dropped.get(n, [])), 1)
                   for n in names}
    report.plate_known = {n: p[2] for n, p in zip(names, maker.plates, strict=True)
                          if p[2] is not None}
    return report


class _MaskMaker:
    """A session's masks frame by frame, into ``partial``: each camera's first look (its
    mask, and the segmenter's landmarks), the coarse visual hull of them all, then each
    mask kept to what the hull agrees with (a camera whose segmenter follows someone else
    looks again inside the hull)."""

    def __init__(self, session, method: str, frames: range, partial: Path, bar) -> None:
        self.session, self.method, self.partial = session, method, partial
        self.names = session.cameras.names
        self.segmenters = []
        if method != "background":
            from pfmocap.vision.segmenter import PersonSegmenter

            self.segmenters = [PersonSegmenter() for _ in self.names]
        self.plates = _plates(session, method, bar)
        self.grid = voxel_grid(session.cameras)
        if partial.exists():
            shutil.rmtree(partial)
        for name in self.names:
            (partial / name).mkdir(parents=True)
        self.keypoints = empty_points(len(frames), len(self.names)) if self.segmenters \
            else None
        self.row_of = {t: row for row, t in enumerate(frames)}

    def frame(self, pool, t: int) -> list[tuple[np.ndarray, int, int]]:
        """Frame ``t``'s masks written, cameras side by side in ``pool``: per camera
        (mask, parts dropped, whether segmented again)."""
        cameras, times = range(len(self.names)), [t] * len(self.names)
        pictures, masks, reduced = zip(*pool.map(self.first_look, cameras, times), strict=True)
        hulls = hull_silhouettes(self.grid, occupied(self.grid, list(reduced)))
        return list(pool.map(self.agree, cameras, times, pictures, masks, reduced, hulls))

    def first_look(self, c: int, t: int):
        picture = self.session.picture(t, c)
        if picture is None:  # a dropped frame: no mask, and the hull carves nothing here
            return None, None, np.ones(self.grid.shapes[c], dtype=bool)
        mask, landmarks = _mask_of(self.method, picture, self.plates[c],
                                   self.segmenters[c] if self.segmenters else None)
        if self.keypoints is not None:
            self.keypoints[self.row_of[t], c] = as_keypoints(landmarks)
        return picture, mask, reduce_mask(mask, self.grid.shapes[c])

    def agree(self, c: int, t: int, picture, mask, reduced, hull
              ) -> tuple[np.ndarray | None, int, int]:
        if picture is None:
            return None, 0, 0
        resegmented = 0
        overlap = (reduced & hull).sum() / max(reduced.sum(), 1)
        if self.segmenters and hull.any() and overlap < HULL_LOST:
            # the segmenter follows someone else: look again inside the hull
            self.segmenters[c].reset()
            probability, landmarks = self.segmenters[c].segment(picture,
                                                                roi=_box_of(hull, mask.shape))
            mask = _fused(self.method, probability, picture, self.plates[c])
            self.keypoints[self.row_of[t], c] = as_keypoints(landmarks)
            resegmented = 1
        dropped = 0
        if hull.any():
            mask, dropped = keep_agreed(mask, hull, reduced if not resegmented else None)
        path = self.partial / self.names[c] / f"{self.session.first_frame + t:06d}.png"
        if not cv2.imwrite(str(path), mask.astype(np.uint8) * 255):
            raise InputError(f"{path.parent}: cannot write the mask of frame {t}")
        return mask, dropped, resegmented


def _fused(method: str, probability: np.ndarray, picture: np.ndarray, plate) -> np.ndarray:
    if method == "segmenter":
        return combine(probability, picture, None, None)
    return combine(probability, picture, plate[0], plate[1])


def _clean(mask: np.ndarray) -> np.ndarray:
    return clean_mask(mask, CLEANING)


def _mask_of(method: str, picture: np.ndarray, plate, segmenter
             ) -> tuple[np.ndarray, np.ndarray | None]:
    """One camera's mask of one frame, cleaned, before the cameras are made to agree, and
    the segmenter's landmarks (None: no segmenter, or nobody found)."""
    if method == "background":
        return _clean(subtract_background(picture, plate[0], RAW)), None
    probability, landmarks = segmenter.segment(picture)
    return _fused(method, probability, picture, plate), landmarks
