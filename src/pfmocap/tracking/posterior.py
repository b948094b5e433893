"""The score every search climbs: a pose likelihood plus the priors on poses.

    log p(x | y) = log p(y | x) + log p(x) + const,

with log p(x) the self-intersection penalty (:mod:`pfmocap.tracking.collisions`) and the
floor's log-prior (:mod:`pfmocap.tracking.floor`) where they are on. The tracker scores
its particles and refinements by it, the initialiser its candidate poses and shapes.
"""

from __future__ import annotations

import numpy as np

from pfmocap.likelihood.protocol import PoseLikelihood


class PosePosterior:
    """``likelihood`` (:class:`~pfmocap.likelihood.protocol.PoseLikelihood`) with the
    priors ``collisions`` (a :class:`~pfmocap.tracking.collisions.SelfIntersection`) and
    ``floor`` (a :class:`~pfmocap.tracking.floor.FloorContact`), each None when off."""

    def __init__(self, likelihood: PoseLikelihood, collisions=None, floor=None) -> None:
        self.likelihood, self.collisions, self.floor = likelihood, collisions, floor

    def score(self, poses: np.ndarray, observation,
              likelihood: PoseLikelihood | None = None) -> np.ndarray:
        """log p(y | x) + log p(x) (N,) of poses (N, D), the likelihood ``likelihood``'s
        if given (the same body at another pyramid level, say)."""
        out = (self.likelihood if likelihood is None else likelihood).log_likelihood(
            poses, observation)
        if self.collisions is not None:
            out = out + self.collisions.penalty(poses)
        return out if self.floor is None else out + self.floor.log_prior(poses)
