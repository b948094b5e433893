"""A last local refinement of a frame's pose, on a finer picture than the search's.

The tracker searches at pyramid level 2, where an annealed cloud of 800 particles is
cheap; but the optimum of that coarse likelihood lies some 20 mm from the truth on clean
sessions, and the finer levels' optima lie nearer (design notes). So each frame ends with
a short separable CMA-ES (``cma`` with a diagonal covariance: a step size per DOF,
learnt) from the weighted mean, on the likelihood at level 1, each DOF's step set by the
motion model's σ. The start is kept unless beaten.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

POPULATION = 48  # candidates a generation: one batch of the likelihood, in parallel


def refine_pose(score: Callable[[np.ndarray], np.ndarray], start: np.ndarray,
                steps: np.ndarray, lower: np.ndarray, upper: np.ndarray, evaluations: int,
                seed: int, population: int = POPULATION) -> tuple[np.ndarray, float, float]:
    """(pose, score before, score after): ``start`` (D,) moved by separable CMA-ES to
    raise ``score`` (poses (N, D) → (N,)) within [lower, upper], for about
    ``evaluations`` scores, the search in units of ``steps`` (D,) about the start."""
    import cma

    start = np.asarray(start, dtype=float)
    steps = np.asarray(steps, dtype=float)
    before = float(score(start[None])[0])
    best, best_score = start, before
    if evaluations < population:
        return best, before, before
    strategy = cma.CMAEvolutionStrategy(np.zeros(len(start)), 1.0, {
        "CMA_diagonal": True, "popsize": population, "maxfevals": evaluations,
        "seed": seed, "verbose": -9})
    while not strategy.stop():
        unit = np.asarray(strategy.ask())
        poses = np.clip(start + unit * steps, lower, upper)
        scores = score(poses)
        with warnings.catch_warnings():  # its check of the diagonal's update, now and then
            warnings.filterwarnings("ignore", message="elements of z2")
            strategy.tell(list(unit), list(-scores))
        k = int(np.argmax(scores))
        if scores[k] > best_score:
            best, best_score = poses[k], float(scores[k])
    return best, before, best_score
