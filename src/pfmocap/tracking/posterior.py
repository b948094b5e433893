"""The score every search climbs: a pose likelihood plus the priors on poses.

    log p(x | y) = log p(y | x) + log p(x) + const,

with log p(x) the self-intersection penalty (:mod:`pfmocap.tracking.collisions`) and the
floor's log-prior (:mod:`pfmocap.tracking.floor`) where they are on. The tracker scores
its particles and refinements by it, the initialiser its candidate poses and shapes; with
a motion model it is a state-space model that :mod:`pfmocap.smc`'s filters run
(:class:`PoseModel`).
"""

from __future__ import annotations

import numpy as np

from pfmocap.likelihood.protocol import PoseLikelihood
from pfmocap.smc.model import StateSpaceModel


class PosePosterior:
    """``likelihood`` (:class:`~pfmocap.likelihood.protocol.PoseLikelihood`) with the
    priors ``collisions`` (a :class:`~pfmocap.tracking.collisions.SelfIntersection`) and
    ``floor`` (a :class:`~pfmocap.tracking.floor.FloorContact`), each None when off."""

    def __init__(self, likelihood: PoseLikelihood, collisions=None, floor=None) -> None:
        self.likelihood, self.collisions, self.floor = likelihood, collisions, floor

    def score(self, poses: np.ndarray, observation,
              likelihood: PoseLikelihood | None = None) -> np.ndarray:
        """log p(y | x) + log p(x) (N,) of poses (N, D), the likelihood ``likelihood``'s
        if given (the same body at another pyramid level, say). The floor's prior and
        the likelihood share one forward kinematics where their skeletons are the same."""
        likelihood = self.likelihood if likelihood is None else likelihood
        transforms = None
        if self.floor is not None and hasattr(likelihood, "log_likelihood_of_transforms") \
                and same_bones(self.floor.skeleton, likelihood.skeleton):
            transforms, _ = likelihood.skeleton.forward_kinematics(np.atleast_2d(poses))
            out = likelihood.log_likelihood_of_transforms(transforms, observation)
        else:
            out = likelihood.log_likelihood(poses, observation)
        if self.collisions is not None:
            out = out + self.collisions.penalty(poses)
        return out if self.floor is None else out + self.floor.log_prior(poses, transforms)


def same_bones(first, second) -> bool:
    """Whether two skeletons pose every state alike (the same compiled kinematics
    tables)."""
    return first is second or all(
        np.array_equal(a, b) for a, b in zip(first.kernel_tables, second.kernel_tables,
                                             strict=True))


class PoseModel(StateSpaceModel):
    """The tracker's state-space model as an :class:`pfmocap.smc.StateSpaceModel`, so that
    smc's filters run on it: particles start round ``first_pose`` (``spread`` × the motion
    model's σ), move by the ``motion`` model (:mod:`pfmocap.tracking.motion`), and are
    weighted by the ``posterior``'s score of their poses given each frame's observation
    (the observations are :class:`pfmocap.vision.observation.Observation`)."""

    def __init__(self, motion, posterior: PosePosterior, first_pose: np.ndarray,
                 spread: float = 0.5) -> None:
        self.motion, self.posterior = motion, posterior
        self.first_pose, self.spread = np.asarray(first_pose, dtype=float), spread

    def initial(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return self.motion.start(self.first_pose, n, rng, spread=self.spread)

    def transition(self, rng: np.random.Generator, t: int, x_prev: np.ndarray) -> np.ndarray:
        return self.motion.step(rng, x_prev)

    def log_likelihood(self, t: int, x: np.ndarray, y) -> np.ndarray:
        return self.posterior.score(self.motion.pose(x), y)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The states' bounds (the joint limits; velocities free), for smc's annealing."""
        d = self.motion.skeleton.layout.size
        lower = np.full(self.motion.state_size, -np.inf)
        upper = np.full(self.motion.state_size, np.inf)
        lower[:d], upper[:d] = self.motion.lower, self.motion.upper
        return lower, upper
