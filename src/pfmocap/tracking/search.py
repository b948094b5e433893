"""Local search of one frame's pose: annealing over chosen DOFs, the others fixed, or a
separable CMA-ES over them all.

Shared by the initialiser (heading, torso, each limb, then everything) and the tracker's
arm recovery (:meth:`pfmocap.tracking.exploration.LimbExploration.recover_arm`). A share
of the first layer's particles can be drawn uniformly within the joint limits, for poses
far from the start (a raised arm when the start hangs it).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pfmocap.body import skeletons
from pfmocap.smc.annealing import anneal
from pfmocap.tracking.refine import refine_pose

#: the limbs searched one at a time, arms first, each from the clavicle or hip down
LIMBS = skeletons.LIMBS
LIMB_EXPLORE = 0.3  # the share of a coarse limb search's particles drawn within the limits


class LocalSearch:
    """Annealing of ``score`` (poses (N, D) → log-likelihoods (N,)) over chosen DOFs."""

    def __init__(self, score: Callable[[np.ndarray], np.ndarray], skeleton,
                 rng: np.random.Generator, n_particles: int, n_layers: int) -> None:
        self.score, self.skeleton, self.rng = score, skeleton, rng
        self.n, self.layers = n_particles, n_layers

    def run(self, state: np.ndarray, dofs: np.ndarray, spread: np.ndarray,
            restarts: int = 1, explore: float = 0.0) -> np.ndarray:
        """The best state found; with ``restarts`` > 1, the best of that many searches.

        The first layer's particles spread round ``state`` by ``spread``; a share
        ``explore`` of them is instead drawn uniformly within the joint limits (of the
        DOFs with finite limits), for poses far from the start."""
        return self.run_scored(state, dofs, spread, restarts, explore)[0]

    def run_scored(self, state: np.ndarray, dofs: np.ndarray, spread: np.ndarray,
                   restarts: int = 1, explore: float = 0.0) -> tuple[np.ndarray, float]:
        """:meth:`run`, and the best state's score."""
        best, best_ll = state, -np.inf
        for _ in range(restarts):
            found, found_ll = self._run_once(state, dofs, spread, explore)
            if found_ll > best_ll:
                best, best_ll = found, found_ll
        return best, best_ll

    def refine(self, state: np.ndarray, steps: np.ndarray, evaluations: int) -> np.ndarray:
        """The state moved by a separable CMA-ES over every DOF
        (:func:`pfmocap.tracking.refine.refine_pose`) for about ``evaluations`` scores, each
        DOF's step ``steps`` (D,), within the joint limits; ``state`` unless beaten."""
        layout = self.skeleton.layout
        found, _, _ = refine_pose(self.score, state, steps, layout.lower, layout.upper,
                                  evaluations, seed=int(self.rng.integers(1, 2 ** 31)))
        return found

    def _run_once(self, state, dofs, spread, explore):
        lower, upper = self.skeleton.layout.lower, self.skeleton.layout.upper
        particles = np.repeat(state[None], self.n, axis=0)
        particles[:, dofs] += self.rng.normal(0.0, 1.0, (self.n, len(dofs))) * spread
        wide = int(explore * self.n)
        if wide:
            bounded = dofs[np.isfinite(lower[dofs]) & np.isfinite(upper[dofs])]
            particles[-wide:, bounded] = self.rng.uniform(lower[bounded], upper[bounded],
                                                          (wide, len(bounded)))
        particles[0] = state
        particles = np.clip(particles, lower, upper)
        sigma = np.zeros(len(state))
        sigma[dofs] = 0.5 * spread
        result = anneal(self.score, particles, sigma, self.layers, 0.5, bounds=(lower, upper),
                        variance_decay=0.6, rng=self.rng)
        return result.best, result.best_log_likelihood


def limb_spread(limb: tuple[str, ...], coarse: bool) -> float:
    """The first layer's spread (rad) of a limb search: arms wider than legs, coarse wider."""
    if not coarse:
        return 0.15
    return 0.6 if limb[0].endswith("clavicle") else 0.4
