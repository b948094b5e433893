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


def default_collectors(skeleton, likelihood) -> list[Collector]:
    """What every track keeps: mean and best poses, the mean's log-likelihood, the ESS and
    the joints' spread."""
    return [MeanPose(), BestPose(), MeanLogLikelihood(likelihood), EffectiveSampleSize(),
            JointSpread(skeleton)]
