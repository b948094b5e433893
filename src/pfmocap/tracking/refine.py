"""A last local refinement of a frame's pose, on a finer picture than the search's.

The tracker searches at pyramid level 2, where an annealed cloud of particles is cheap; but
the optimum of that coarse likelihood lies some 20 mm from the truth on clean sessions,
and the finer levels' optima lie nearer (design notes). So each frame ends with a short
separable CMA-ES (a step size per DOF, learnt: Ros & Hansen, "A simple modification in
CMA-ES achieving linear time and space complexity", PPSN 2008) from the weighted mean, on
the likelihood at level 1, each DOF's step set by the motion model's σ. The start is kept
unless beaten.

The strategy is :class:`pfmocap.smc.cma.SeparableCMA`, not pycma's: pycma's bookkeeping
cost 3 ms a generation, 0.19 s of a frame's 63 generations — a tenth of a real frame's
tracking — and this one costs ~0.1 ms.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pfmocap.smc.cma import SeparableCMA

POPULATION = 48  # candidates a generation: one batch of the likelihood, in parallel


def refine_pose(score: Callable[[np.ndarray], np.ndarray], start: np.ndarray,
                steps: np.ndarray, lower: np.ndarray, upper: np.ndarray, evaluations: int,
                seed: int, population: int = POPULATION,
                strategy: type = SeparableCMA) -> tuple[np.ndarray, float, float]:
    """(pose, score before, score after): ``start`` (D,) moved by CMA-ES (``strategy``:
    :mod:`pfmocap.smc.cma`'s separable, or its full :class:`~pfmocap.smc.cma.CMA`) to
    raise ``score`` (poses (N, D) → (N,)) within [lower, upper], for about
    ``evaluations`` scores (whole generations, until they are spent), the search in units of
    ``steps`` (D,) about the start; the best pose scored is kept, the start unless beaten."""
    start = np.asarray(start, dtype=float)
    steps = np.asarray(steps, dtype=float)
    before = float(score(start[None])[0])
    best, best_score = start, before
    if evaluations < population:
        return best, before, before
    search = strategy(np.zeros(len(start)), 1.0, population, np.random.default_rng(seed))
    spent = 0
    while spent < evaluations:
        unit = search.ask()
        poses = np.clip(start + unit * steps, lower, upper)
        scores = score(poses)
        spent += len(poses)
        search.tell(-scores)
        k = int(np.argmax(scores))
        if scores[k] > best_score:
            best, best_score = poses[k], float(scores[k])
    return best, before, best_score
