"""Motion models: how a pose may move from one frame to the next.

Noise scales come from the frame rate and each DOF's type: σ = rate / fps, with
``rate`` the speed a DOF plausibly reaches in ordinary motion (m/s for the root's
translation, rad/s for angles, :data:`RATES`). A walk at 60 Hz thus lets the
root move about 1.7 cm and an elbow turn 0.1 rad a frame.

* :class:`RandomWalk`: xₜ = xₜ₋₁ + ε, ε ~ N(0, diag σ²).
* :class:`ConstantVelocity`: the state is [pose, velocity per frame]; the pose
  moves by its velocity plus noise, the velocity drifts with noise (σ / 2 on the
  pose, σ on the velocity).

Both keep poses inside the joint limits, by ``limits``: "reflect" (fold back
inside), "clip" (stop at the limit) or "reject" (draw again, up to 10 times,
then clip).
"""

from __future__ import annotations

import numpy as np

from pfmocap.body.skeleton import Skeleton
from pfmocap.errors import InputError
from pfmocap.smc.annealing import apply_bounds
from pfmocap.smc.random import standard_normal

#: plausible speed of each kind of DOF in ordinary motion (m/s, rad/s), by joint name
RATES = {
    "translation": 1.0, "root": 1.5, "spine": 1.5, "thorax": 1.5, "neck": 2.0, "head": 3.0,
    "clavicle": 2.0, "shoulder": 4.0, "elbow": 6.0, "wrist": 3.0, "hip": 4.0, "knee": 6.0,
    "ankle": 4.0, "toe": 3.0,
}
LIMIT_MODES = ("reflect", "clip", "reject")
REJECT_TRIES = 10


def noise_scales(skeleton: Skeleton, fps: float, rates: dict[str, float] | None = None
                 ) -> np.ndarray:
    """σ (D,) of each DOF per frame at ``fps``: its :data:`RATES` entry / fps."""
    if fps <= 0:
        raise InputError(f"fps must be positive, got {fps}")
    table = {**RATES, **(rates or {})}
    sigma = np.empty(skeleton.layout.size)
    for joint, block in zip(skeleton.joints, skeleton.layout.slices, strict=True):
        kind = joint.name.split("_")[-1]
        if joint.kind == "free":
            sigma[block.start:block.start + 3] = table["translation"]
            sigma[block.start + 3:block.stop] = table["root"]
        else:
            sigma[block] = table.get(kind, table["spine"])
    return sigma / fps


class _Limited:
    """What both models share: per-DOF noise from the frame rate, and the joint limits."""

    def __init__(self, skeleton: Skeleton, fps: float, scale: float = 1.0,
                 limits: str = "reflect", rates: dict[str, float] | None = None) -> None:
        if limits not in LIMIT_MODES:
            raise InputError(f"limits must be one of {', '.join(LIMIT_MODES)}, got {limits!r}")
        self.skeleton, self.limits = skeleton, limits
        self.lower, self.upper = skeleton.layout.lower, skeleton.layout.upper
        self.sigma = scale * noise_scales(skeleton, fps, rates)

    def _bounded_step(self, rng: np.random.Generator, start: np.ndarray,
                      sigma: np.ndarray) -> np.ndarray:
        moved = start + standard_normal(rng, start.shape) * sigma
        if self.limits == "reject":
            for _ in range(REJECT_TRIES):
                outside = np.any((moved < self.lower) | (moved > self.upper), axis=1)
                if not outside.any():
                    break
                moved[outside] = start[outside] + standard_normal(
                    rng, (int(outside.sum()), start.shape[1])) * sigma
            return np.clip(moved, self.lower, self.upper)
        return apply_bounds(moved, self.lower, self.upper, mode=self.limits)


class RandomWalk(_Limited):
    """xₜ = xₜ₋₁ + ε within the joint limits (see the module's docstring)."""

    @property
    def state_size(self) -> int:
        return self.skeleton.layout.size

    def pose(self, states: np.ndarray) -> np.ndarray:
        """The pose part of filter states."""
        return states

    def start(self, pose: np.ndarray, n: int, rng: np.random.Generator,
              spread: float = 1.0) -> np.ndarray:
        """n particles round a first pose, scattered by ``spread`` × σ."""
        return self._bounded_step(rng, np.repeat(np.atleast_2d(pose), n, axis=0),
                                  spread * self.sigma)

    def step(self, rng: np.random.Generator, states: np.ndarray) -> np.ndarray:
        return self._bounded_step(rng, states, self.sigma)


class ConstantVelocity(_Limited):
    """States [pose, velocity per frame]: xₜ = xₜ₋₁ + vₜ₋₁ + ε/2, vₜ = vₜ₋₁ + η."""

    @property
    def state_size(self) -> int:
        return 2 * self.skeleton.layout.size

    def pose(self, states: np.ndarray) -> np.ndarray:
        return states[:, :self.skeleton.layout.size]

    def start(self, pose: np.ndarray, n: int, rng: np.random.Generator,
              spread: float = 1.0) -> np.ndarray:
        d = self.skeleton.layout.size
        poses = self._bounded_step(rng, np.repeat(np.atleast_2d(pose), n, axis=0),
                                   spread * self.sigma)
        return np.hstack([poses, np.zeros((n, d))])

    def step(self, rng: np.random.Generator, states: np.ndarray) -> np.ndarray:
        d = self.skeleton.layout.size
        pose, velocity = states[:, :d], states[:, d:]
        velocity = velocity + standard_normal(rng, velocity.shape) * self.sigma
        moved = self._bounded_step(rng, pose + velocity, 0.5 * self.sigma)
        return np.hstack([moved, moved - pose])
