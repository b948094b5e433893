"""CMA-ES, full and separable, held to pycma's own strategies on standard functions."""

import warnings

import numpy as np
import pytest

from pfmocap.smc.cma import CMA, SeparableCMA


def _minimise_ours(strategy_class, f, start, budget, seed, population):
    strategy, spent = strategy_class(start, 1.0, population, np.random.default_rng(seed)), 0
    while spent < budget:
        candidates = strategy.ask()
        strategy.tell(f(candidates))
        spent += len(candidates)
    return f(strategy.mean[None])[0]


def _minimise_pycma(f, start, budget, seed, population, **options):
    import cma

    strategy = cma.CMAEvolutionStrategy(start, 1.0, {
        "popsize": population, "maxfevals": budget, "seed": seed, "verbose": -9,
        "tolfun": 0, "tolx": 0, "tolfunhist": 0, "tolflatfitness": 10 ** 9, **options})
    while not strategy.stop():
        candidates = np.asarray(strategy.ask())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            strategy.tell(list(candidates), list(f(candidates)))
    return f(np.asarray(strategy.mean)[None])[0]


def _ellipsoid(dimensions, conditioning, rotated):
    """Σ c_i (Qx)_i² with conditions c from 1 to ``conditioning``; Q a fixed rotation or
    the identity (axis-parallel)."""
    scales = conditioning ** (np.arange(dimensions) / (dimensions - 1))
    rotation = np.linalg.qr(np.random.default_rng(0).normal(size=(dimensions, dimensions)))[0] \
        if rotated else np.eye(dimensions)
    return lambda x: np.sum(scales * (np.atleast_2d(x) @ rotation) ** 2, axis=1)


@pytest.mark.parametrize("dimensions, conditioning, budget", [(40, 1.0, 3000),
                                                               (20, 1e6, 20000)])
def test_the_separable_strategy_converges_as_pycmas_does(dimensions, conditioning, budget):
    """On the sphere and on an axis-parallel ellipsoid of condition 10⁶, from ones, the
    strategy gets (median of five seeds) at least as near the minimum as pycma's separable
    CMA-ES (``CMA_diagonal``) in the same evaluations: 0.005 vs 0.009 on the sphere at
    3,000, 1e-37 vs 1e-22 on the ellipsoid at 20,000 when written."""
    f, start = _ellipsoid(dimensions, conditioning, rotated=False), np.ones(dimensions)
    ours = np.median([_minimise_ours(SeparableCMA, f, start, budget, seed, 48)
                      for seed in range(1, 6)])
    theirs = np.median([_minimise_pycma(f, start, budget, seed, 48, CMA_diagonal=True)
                        for seed in range(1, 6)])
    assert ours <= theirs, (ours, theirs)
    assert ours < 1e-2 * f(start[None])[0]


@pytest.mark.parametrize("dimensions, conditioning, budget", [(10, 1e4, 4000),
                                                               (20, 1e3, 6000)])
def test_the_full_strategy_learns_a_rotated_ellipsoid_as_pycmas_does(dimensions, conditioning,
                                                                     budget):
    """On a rotated ellipsoid, from ones, in generations of 16 (the polish's): the full
    covariance gets (median of five seeds) within a factor 10 of pycma's CMA-ES (its
    default: active, as ours) — 1.2e-13 vs 4.7e-14 and 3.4e-8 vs 7.6e-9 when written —
    where the separable strategy, blind to the rotation, stays at 2.5–3."""
    f, start = _ellipsoid(dimensions, conditioning, rotated=True), np.ones(dimensions)
    ours = np.median([_minimise_ours(CMA, f, start, budget, seed, 16) for seed in range(1, 6)])
    theirs = np.median([_minimise_pycma(f, start, budget, seed, 16) for seed in range(1, 6)])
    separable = np.median([_minimise_ours(SeparableCMA, f, start, budget, seed, 16)
                           for seed in range(1, 6)])
    assert ours <= 10 * theirs, (ours, theirs)
    assert ours < 1e-6 and separable > 1e5 * ours, (ours, separable)


def test_the_learnt_covariance_is_the_inverse_hessians_shape():
    """After 2,000 evaluations of a 10-D rotated ellipsoid of condition 10⁴, C^½ H C^½ has
    a condition of 4–7 (when written; H's own is 10⁴): C has learnt the ridge's axes and
    their lengths, and stays positive definite under the negative weights."""
    dimensions = 10
    rotation = np.linalg.qr(np.random.default_rng(0).normal(size=(dimensions, dimensions)))[0]
    scales = 1e4 ** (np.arange(dimensions) / (dimensions - 1))
    hessian = rotation @ np.diag(scales) @ rotation.T
    f = _ellipsoid(dimensions, 1e4, rotated=True)
    strategy, spent = CMA(np.ones(dimensions), 1.0, 16, np.random.default_rng(1)), 0
    while spent < 2000:
        candidates = strategy.ask()
        strategy.tell(f(candidates))
        spent += len(candidates)
    values, vectors = np.linalg.eigh(strategy.covariance)
    assert values.min() > 0
    root = vectors @ np.diag(np.sqrt(values)) @ vectors.T
    shaped = np.linalg.eigvalsh(root @ hessian @ root)
    assert shaped.max() / shaped.min() < 20, shaped.max() / shaped.min()
    assert strategy.negative_weights.sum() < 0 and np.isclose(strategy.weights.sum(), 1.0)


@pytest.mark.parametrize("strategy_class", [CMA, SeparableCMA])
def test_a_strategy_is_seeded_and_asks_before_it_is_told(strategy_class):
    def f(x):
        return np.sum((x - 0.5) ** 2, axis=1)

    runs = [_minimise_ours(strategy_class, f, np.zeros(6), 480, seed, 8) for seed in (3, 3, 4)]
    assert runs[0] == runs[1] != runs[2]
    with pytest.raises(RuntimeError, match="ask"):
        strategy_class(np.zeros(3), 1.0, 8, np.random.default_rng(0)).tell(np.zeros(8))
