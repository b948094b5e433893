"""A last local refinement of a frame's pose, on a finer picture than the search's.

The tracker searches at pyramid level 2, where an annealed cloud of particles is cheap; but
the optimum of that coarse likelihood lies some 20 mm from the truth on clean sessions,
and the finer levels' optima lie nearer (design notes). So each frame ends with a short
separable CMA-ES (a step size per DOF, learnt: Ros & Hansen, "A simple modification in
CMA-ES achieving linear time and space complexity", PPSN 2008) from the weighted mean, on
the likelihood at level 1, each DOF's step set by the motion model's σ. The start is kept
unless beaten.

The strategy is written here, not taken from ``cma`` (pycma, which the initialiser's
polish uses with a full covariance): pycma's bookkeeping cost 3 ms a generation, 0.19 s
of a frame's 63 generations — a tenth of a real frame's tracking — and this one costs
~0.1 ms. The tests hold it to pycma's own separable strategy on standard functions.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

POPULATION = 48  # candidates a generation: one batch of the likelihood, in parallel


class SeparableCMA:
    """Separable CMA-ES minimising a function of (D,) vectors: ask a generation of
    ``population`` candidates (λ, D), tell their values (λ,) — lower is better. The default
    parameters of Hansen's tutorial (arXiv:1604.00772, table 1), the covariance's learning
    rates raised by (D + 2) / 3 as Ros & Hansen's diagonal version has them."""

    def __init__(self, mean: np.ndarray, sigma: float, population: int,
                 rng: np.random.Generator) -> None:
        self.mean = np.array(mean, dtype=float)
        n = self.mean.size
        self.sigma, self.population, self.rng = float(sigma), int(population), rng
        self.variances = np.ones(n)  # the diagonal covariance C
        self.path_sigma, self.path_c = np.zeros(n), np.zeros(n)
        self.generation = 0
        mu = self.population // 2
        weights = np.log((self.population + 1) / 2) - np.log(np.arange(1, mu + 1))
        self.weights = weights / weights.sum()
        self.mu_eff = 1.0 / np.sum(self.weights ** 2)
        mu_eff = self.mu_eff
        self.c_sigma = (mu_eff + 2) / (n + mu_eff + 5)
        self.d_sigma = 1 + 2 * max(0.0, np.sqrt((mu_eff - 1) / (n + 1)) - 1) + self.c_sigma
        self.c_c = (4 + mu_eff / n) / (n + 4 + 2 * mu_eff / n)
        c_1 = 2 / ((n + 1.3) ** 2 + mu_eff)
        c_mu = 2 * (mu_eff - 2 + 1 / mu_eff) / ((n + 2) ** 2 + mu_eff)
        diagonal = (n + 2) / 3
        self.c_1 = min(1.0, diagonal * c_1)
        self.c_mu = min(1.0 - self.c_1, diagonal * c_mu)
        self.expected_norm = np.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n ** 2))
        self._steps: np.ndarray | None = None

    def ask(self) -> np.ndarray:
        """A generation of candidates (λ, D) drawn about the mean."""
        self._steps = self.rng.standard_normal((self.population, self.mean.size)) \
            * np.sqrt(self.variances)
        return self.mean + self.sigma * self._steps

    def tell(self, values: np.ndarray) -> None:
        """Update the mean, the step size and the covariance from the last generation's
        ``values`` (λ,), in the order :meth:`ask` gave the candidates."""
        if self._steps is None:
            raise RuntimeError("tell() before ask()")
        order = np.argsort(values, kind="stable")[:self.weights.size]
        selected = self._steps[order]
        step = self.weights @ selected
        self.mean = self.mean + self.sigma * step
        cs, cc = self.c_sigma, self.c_c
        self.path_sigma = (1 - cs) * self.path_sigma \
            + np.sqrt(cs * (2 - cs) * self.mu_eff) * step / np.sqrt(self.variances)
        norm = np.linalg.norm(self.path_sigma)
        self.generation += 1
        stalled = norm / np.sqrt(1 - (1 - cs) ** (2 * self.generation)) \
            >= (1.4 + 2 / (self.mean.size + 1)) * self.expected_norm
        h_sigma = 0.0 if stalled else 1.0
        self.path_c = (1 - cc) * self.path_c \
            + h_sigma * np.sqrt(cc * (2 - cc) * self.mu_eff) * step
        lost = (1 - h_sigma) * cc * (2 - cc)  # what the path missed while stalled
        self.variances = (1 - self.c_1 - self.c_mu) * self.variances \
            + self.c_1 * (self.path_c ** 2 + lost * self.variances) \
            + self.c_mu * (self.weights @ selected ** 2)
        self.sigma *= np.exp(cs / self.d_sigma * (norm / self.expected_norm - 1))
        self._steps = None


def refine_pose(score: Callable[[np.ndarray], np.ndarray], start: np.ndarray,
                steps: np.ndarray, lower: np.ndarray, upper: np.ndarray, evaluations: int,
                seed: int, population: int = POPULATION) -> tuple[np.ndarray, float, float]:
    """(pose, score before, score after): ``start`` (D,) moved by separable CMA-ES to
    raise ``score`` (poses (N, D) → (N,)) within [lower, upper], for about
    ``evaluations`` scores (whole generations, until they are spent), the search in units of
    ``steps`` (D,) about the start."""
    start = np.asarray(start, dtype=float)
    steps = np.asarray(steps, dtype=float)
    before = float(score(start[None])[0])
    best, best_score = start, before
    if evaluations < population:
        return best, before, before
    strategy = SeparableCMA(np.zeros(len(start)), 1.0, population, np.random.default_rng(seed))
    spent = 0
    while spent < evaluations:
        unit = strategy.ask()
        poses = np.clip(start + unit * steps, lower, upper)
        scores = score(poses)
        spent += len(poses)
        strategy.tell(-scores)
        k = int(np.argmax(scores))
        if scores[k] > best_score:
            best, best_score = poses[k], float(scores[k])
    return best, before, best_score
