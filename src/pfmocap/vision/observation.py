"""One frame's observation of every camera, computed once and shared by every particle.

``observe(session, t)`` gives each camera's grey picture and foreground mask —
the session's own mask where it has one, else background subtraction against
the session's plate (``masks="auto"``), or one of them by name — and keeps the
maps that likelihoods derive from them (edge maps, distance maps, pyramids)
in a per-frame cache, so that each is computed once whatever the number of
particles.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from pfmocap.errors import InputError
from pfmocap.vision.edges import grey
from pfmocap.vision.foreground import subtract_background
from pfmocap.vision.keypoints import agreeing_keypoints

MASK_SOURCES = ("auto", "session", "background")


@dataclass
class Observation:
    """Frame ``t``: ``images`` (grey uint8, one a camera), ``masks`` (bool, or None where a
    camera has none), the 2D body ``keypoints`` (C, 33, 3: x, y, visibility; None where the
    session has none; :mod:`pfmocap.vision.keypoints`), which cameras have a picture
    (``seen``), and a cache of derived maps (:meth:`derived`)."""

    t: int
    images: list[np.ndarray]
    masks: list[np.ndarray | None]
    _cache: dict = field(default_factory=dict, repr=False)
    keypoints: np.ndarray | None = None
    #: per camera, whether it has a picture of the frame (one that dropped it has a black
    #: picture, no mask and no keypoints: every likelihood leaves it out)
    seen: list[bool] | None = None

    @property
    def n_cameras(self) -> int:
        return len(self.images)

    def derived(self, name: str, camera: int, compute: Callable[[], np.ndarray]):
        """The map ``name`` of ``camera``, computed by ``compute()`` the first time."""
        key = (name, camera)
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]


def observe(session, t: int, masks: str = "auto", keypoints: bool = True) -> Observation:
    """The observation of frame ``t`` of a session (see the module's docstring), with the
    session's 2D keypoints where it has them and ``keypoints`` is on — those that disagree
    with the other cameras' unseen (:func:`pfmocap.vision.keypoints.agreeing_keypoints`)."""
    if masks not in MASK_SOURCES:
        raise InputError(f"masks must be one of {', '.join(MASK_SOURCES)}, got {masks!r}")

    picture = getattr(session, "picture", session.frame)  # None: the camera dropped it

    def view(c: int) -> tuple[np.ndarray, np.ndarray | None, bool]:
        frame = picture(t, c)
        if frame is None:  # a dropped frame: the camera sits this one out
            width, height = session.cameras[c].size
            return np.zeros((height, width), np.uint8), None, False
        mask = session.mask(t, c) if masks in ("auto", "session") else None
        if mask is None and masks in ("auto", "background"):
            plate = session.background(c)
            if plate is not None:
                mask = subtract_background(frame, plate)
        return grey(frame), mask, True

    # one thread a camera: OpenCV decodes videos and PNGs without the GIL (each camera has
    # its own reader), 4 full-HD cameras in 0.06 s against 0.12 one after another
    with ThreadPoolExecutor(max_workers=max(1, len(session.cameras))) as pool:
        images, found, seen = (list(v) for v in zip(
            *pool.map(view, range(len(session.cameras))), strict=True))
    if not any(seen):
        raise InputError(f"{session.path}: no camera has a picture of frame {t}")
    if all(m is None for m in found):
        raise InputError(f"{session.path}: frame {t} has no foreground mask in any camera "
                         f"(no masks/ and no background/ plates)")
    found_keypoints = session.keypoints if keypoints else None
    points = None if found_keypoints is None else found_keypoints.at(t)
    if points is not None:
        points = points.copy()
        points[~np.array(seen)] = np.nan  # no picture, no keypoint
        points = agreeing_keypoints(points, session.cameras)
    return Observation(t, images, found, keypoints=points, seen=seen)
