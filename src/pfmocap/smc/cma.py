"""CMA-ES, the covariance matrix adaptation evolution strategy, minimising a function of
(D,) vectors a generation at a time: :meth:`ask` for λ candidates (λ, D), :meth:`tell`
their values (λ,), lower being better.

Two strategies, with the default parameters of Hansen's tutorial (arXiv:1604.00772,
table 1; positive recombination weights, c_m = 1):

* :class:`CMA`, the full covariance (its eigendecomposition renewed before a generation
  is drawn whenever it has changed enough), which learns ridges between the dimensions —
  the initialiser's polish of shape and pose together;
* :class:`SeparableCMA`, a variance a dimension (Ros & Hansen, "A simple modification in
  CMA-ES achieving linear time and space complexity", PPSN 2008), the covariance's
  learning rates raised by (D + 2) / 3 — the tracker's last refinement of a frame.

They are written here rather than taken from ``cma`` (pycma): its import costs ~1.9 s
(scipy.stats and matplotlib), a tenth of an initialisation, and its bookkeeping ~3 ms a
generation, against ~0.1 ms here. The tests hold both to pycma's own strategies on
standard functions.
"""

from __future__ import annotations

import numpy as np


class _Strategy:
    """What both strategies share: the mean, the step size σ and its path, the
    recombination weights and the learning rates (``boost``: the covariance's rates
    raised by that factor, capped as they must be)."""

    def __init__(self, mean: np.ndarray, sigma: float, population: int,
                 rng: np.random.Generator, boost: float) -> None:
        self.mean = np.array(mean, dtype=float)
        n = self.mean.size
        self.sigma, self.population, self.rng = float(sigma), int(population), rng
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
        self.c_1 = min(1.0, boost * c_1)
        self.c_mu = min(1.0 - self.c_1, boost * c_mu)
        self.expected_norm = np.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n ** 2))
        self._steps: np.ndarray | None = None  # the last generation's y = C^½ z

    def _select(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The last generation's steps (λ, D), best first, and the weighted mean of the μ
        best; the mean moved by σ times it."""
        if self._steps is None:
            raise RuntimeError("tell() before ask()")
        ranked = self._steps[np.argsort(values, kind="stable")]
        step = self.weights @ ranked[:self.weights.size]
        self.mean = self.mean + self.sigma * step
        self._steps = None
        return ranked, step

    def _paths(self, step: np.ndarray, whiten) -> float:
        """The evolution paths after a generation whose mean moved by σ·``step``
        (``whiten``: v ↦ C^-½ v); the step size updated. Returns the variance the
        rank-one path missed while it stalled (δ(h_σ))."""
        cs, cc = self.c_sigma, self.c_c
        self.path_sigma = (1 - cs) * self.path_sigma \
            + whiten(np.sqrt(cs * (2 - cs) * self.mu_eff) * step)
        norm = np.linalg.norm(self.path_sigma)
        self.generation += 1
        stalled = norm / np.sqrt(1 - (1 - cs) ** (2 * self.generation)) \
            >= (1.4 + 2 / (self.mean.size + 1)) * self.expected_norm
        h_sigma = 0.0 if stalled else 1.0
        self.path_c = (1 - cc) * self.path_c \
            + h_sigma * np.sqrt(cc * (2 - cc) * self.mu_eff) * step
        self.sigma *= np.exp(cs / self.d_sigma * (norm / self.expected_norm - 1))
        return (1 - h_sigma) * cc * (2 - cc)


class SeparableCMA(_Strategy):
    """Separable CMA-ES: a diagonal covariance, learnt faster (see the module)."""

    def __init__(self, mean: np.ndarray, sigma: float, population: int,
                 rng: np.random.Generator) -> None:
        super().__init__(mean, sigma, population, rng, boost=(np.size(mean) + 2) / 3)
        self.variances = np.ones(self.mean.size)  # the diagonal covariance C

    def ask(self) -> np.ndarray:
        """A generation of candidates (λ, D) drawn about the mean."""
        self._steps = self.rng.standard_normal((self.population, self.mean.size)) \
            * np.sqrt(self.variances)
        return self.mean + self.sigma * self._steps

    def tell(self, values: np.ndarray) -> None:
        """Update the mean, the step size and the covariance from the last generation's
        ``values`` (λ,), in the order :meth:`ask` gave the candidates."""
        ranked, step = self._select(values)
        selected = ranked[:self.weights.size]
        lost = self._paths(step, lambda v: v / np.sqrt(self.variances))
        self.variances = (1 - self.c_1 - self.c_mu) * self.variances \
            + self.c_1 * (self.path_c ** 2 + lost * self.variances) \
            + self.c_mu * (self.weights @ selected ** 2)


class CMA(_Strategy):
    """CMA-ES with the full covariance (see the module), active: the λ − μ worst steps
    of a generation take variance away along themselves (negative recombination weights,
    the tutorial's default and pycma's)."""

    def __init__(self, mean: np.ndarray, sigma: float, population: int,
                 rng: np.random.Generator) -> None:
        super().__init__(mean, sigma, population, rng, boost=1.0)
        n = self.mean.size
        mu = self.weights.size
        worst = np.log((self.population + 1) / 2) - np.log(np.arange(mu + 1,
                                                                      self.population + 1))
        mu_eff_worst = worst.sum() ** 2 / np.sum(worst ** 2)
        scale = min(1 + self.c_1 / self.c_mu, 1 + 2 * mu_eff_worst / (self.mu_eff + 2),
                    (1 - self.c_1 - self.c_mu) / (n * self.c_mu))
        self.negative_weights = scale * worst / np.abs(worst).sum()
        self.covariance = np.eye(n)
        self._axes, self._scales = np.eye(n), np.ones(n)  # C = B diag(d²) Bᵀ
        self._decomposed = 0  # the generation C was last decomposed at
        # renew the decomposition after this many generations (the tutorial's B.2)
        self._renew_every = max(1, int(1 / (10 * n * (self.c_1 + self.c_mu))))

    def ask(self) -> np.ndarray:
        """A generation of candidates (λ, D) drawn about the mean."""
        if self.generation - self._decomposed >= self._renew_every:
            self._decompose()
        z = self.rng.standard_normal((self.population, self.mean.size))
        self._steps = (z * self._scales) @ self._axes.T
        return self.mean + self.sigma * self._steps

    def _decompose(self) -> None:
        self.covariance = np.triu(self.covariance) + np.triu(self.covariance, 1).T
        eigenvalues, self._axes = np.linalg.eigh(self.covariance)
        self._scales = np.sqrt(np.maximum(eigenvalues, 1e-300))
        self._decomposed = self.generation

    def tell(self, values: np.ndarray) -> None:
        """Update the mean, the step size and the covariance from the last generation's
        ``values`` (λ,), in the order :meth:`ask` gave the candidates."""
        ranked, step = self._select(values)
        lost = self._paths(step, lambda v: self._axes @ ((self._axes.T @ v) / self._scales))
        mu = self.weights.size
        worst = ranked[mu:]
        # each worst step rescaled to the length a step of N(0, C) has: n in C's metric
        lengths = np.sum(((worst @ self._axes) / self._scales) ** 2, axis=1)
        weights = np.concatenate([self.weights,
                                  self.negative_weights * self.mean.size / lengths])
        rank_mu = (ranked * weights[:, None]).T @ ranked
        total = 1.0 + self.negative_weights.sum()  # Σ w_j, the negative ones included
        self.covariance = (1 - self.c_1 - self.c_mu * total + self.c_1 * lost) \
            * self.covariance + self.c_1 * np.outer(self.path_c, self.path_c) \
            + self.c_mu * rank_mu
