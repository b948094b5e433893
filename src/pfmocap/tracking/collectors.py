"""What the tracker keeps of each frame: collectors of the weighted sample.

After each frame's search the tracker hands a :class:`TrackedFrame` — the particles'
poses and normalised weights before resampling, the best pose, the observation — to
its collectors, each of which returns one value a frame under its ``name`` (as the
``particles`` library's collectors do for its SMC steps). The defaults
(:func:`default_collectors`) give :class:`pfmocap.tracking.tracker.TrackResult`'s
per-frame arrays; pass more to :class:`~pfmocap.tracking.tracker.Tracker` to keep
something else (they come back in ``TrackResult.extra``, and in checkpoints).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol

import numpy as np


@dataclass
class TrackedFrame:
    """Frame ``t`` after its search: the particles' ``poses`` (N, D) with normalised
    ``weights`` (N,), the ``best`` pose (D,) and the ``observation`` they were scored on."""

    t: int
    poses: np.ndarray
    weights: np.ndarray
    best: np.ndarray
    observation: Any

    @cached_property
    def mean(self) -> np.ndarray:
        """The weighted mean pose (D,)."""
        return self.weights @ self.poses


class Collector(Protocol):
    """Returns one value (a number or an array) a frame, kept under ``name``."""

    name: str

    def collect(self, frame: TrackedFrame) -> Any: ...


class MeanPose:
    """The weighted mean pose: the tracker's estimate (``states``)."""

    name = "states"

    def collect(self, frame: TrackedFrame) -> np.ndarray:
        return frame.mean


class BestPose:
    """The best-scoring pose of the frame's search (``best``)."""

    name = "best"

    def collect(self, frame: TrackedFrame) -> np.ndarray:
        return frame.best


class MeanLogLikelihood:
    """``likelihood``'s log-likelihood of the mean pose (``log_likelihood``)."""

    name = "log_likelihood"

    def __init__(self, likelihood) -> None:
        self.likelihood = likelihood

    def collect(self, frame: TrackedFrame) -> float:
        return float(self.likelihood.log_likelihood(frame.mean[None], frame.observation)[0])


class EffectiveSampleSize:
    """1 / Σ w², before resampling (``ess``)."""

    name = "ess"

    def collect(self, frame: TrackedFrame) -> float:
        return float(1.0 / (frame.weights @ frame.weights))


class JointSpread:
    """Each joint's weighted RMS distance from its weighted mean, mm (``spread``)."""

    name = "spread"

    def __init__(self, skeleton) -> None:
        self.skeleton = skeleton

    def collect(self, frame: TrackedFrame) -> np.ndarray:
        joints = self.skeleton.joint_positions(frame.poses)
        centre = np.einsum("n,njc->jc", frame.weights, joints)
        return np.sqrt(np.einsum("n,nj->j", frame.weights,
                                 np.sum((joints - centre) ** 2, axis=-1))) * 1000.0


class CamerasSeen:
    """Which cameras had a picture of the frame (``cameras_seen``, C bools): one that
    dropped it sat the frame out (:class:`pfmocap.vision.observation.Observation`)."""

    name = "cameras_seen"

    def collect(self, frame: TrackedFrame) -> np.ndarray:
        seen = getattr(frame.observation, "seen", None)
        return (np.ones(frame.observation.n_cameras, bool) if seen is None
                else np.array(seen, dtype=bool))


class CameraAgreement:
    """Per camera, the IoU of the mean pose's silhouette (the whole mesh of ``model`` at
    ``shape``) with the frame's mask at pyramid ``levels`` (one a camera) — ``camera_iou``,
    NaN where a camera has no mask or an empty one: what shows a camera the others
    disagree with (:func:`pfmocap.checks.disagreeing_cameras`)."""

    name = "camera_iou"

    def __init__(self, model, shape: np.ndarray, cameras, levels) -> None:
        self.model, self.shape, self.cameras = model, shape, cameras
        self.levels = tuple(int(level) for level in levels)

    def collect(self, frame: TrackedFrame) -> np.ndarray:
        from pfmocap.likelihood.silhouette_edge import level_pixels, mask_at_level
        from pfmocap.vision.raster import intersection_over_union, rasterise

        vertices = self.model.vertices(self.shape, frame.mean[None])[0]
        out = np.full(len(self.cameras), np.nan)
        for c, camera in enumerate(self.cameras):
            if frame.observation.masks[c] is None:
                continue
            mask = mask_at_level(frame.observation, c, self.levels[c])
            if not mask.any():
                continue
            pixels = level_pixels(camera.project(vertices), self.levels[c])
            silhouette = rasterise(pixels, self.model.faces, mask.shape[::-1])
            out[c] = intersection_over_union(silhouette, mask)
        return out


def default_collectors(skeleton, likelihood) -> list[Collector]:
    """What every track keeps: mean and best poses, the mean's log-likelihood, the ESS and
    the joints' spread."""
    return [MeanPose(), BestPose(), MeanLogLikelihood(likelihood), EffectiveSampleSize(),
            JointSpread(skeleton)]
