"""Local search of one pose: annealing over chosen DOFs leaves the others alone; the
separable CMA-ES over every DOF climbs a bowl, keeps to the joint limits, and keeps the
start unless beaten."""

import numpy as np

from pfmocap.body import load_body_model
from pfmocap.body.skeletons import RIGHT_ARM, neutral_state
from pfmocap.tracking.search import LocalSearch


def bowl(target: np.ndarray, scale: np.ndarray):
    """A score (N, D) → (N,) highest at ``target``."""
    return lambda x: -(((x - target) / scale) ** 2).sum(axis=1)


def setup():
    skeleton = load_body_model("pca").skeleton
    layout = skeleton.layout
    start = layout.clip(neutral_state(skeleton))
    target = layout.clip(start + np.random.default_rng(3).normal(0.0, 0.1, layout.size))
    scale = np.full(layout.size, 0.1)
    return skeleton, start, target, scale


def test_the_annealing_moves_only_the_dofs_searched():
    skeleton, start, target, scale = setup()
    search = LocalSearch(bowl(target, scale), skeleton, np.random.default_rng(0), 200, 6)
    dofs = skeleton.dof_indices(RIGHT_ARM)
    found = search.run(start, dofs, np.full(len(dofs), 0.2))
    others = np.setdiff1d(np.arange(len(start)), dofs)
    np.testing.assert_allclose(found[others], start[others], rtol=0, atol=1e-12)
    assert np.abs(found[dofs] - target[dofs]).max() < np.abs(start[dofs] - target[dofs]).max()


def test_the_refinement_climbs_every_dof_within_the_limits():
    skeleton, start, target, scale = setup()
    layout = skeleton.layout
    outside = target.copy()
    bounded = np.flatnonzero(np.isfinite(layout.upper))[0]
    outside[bounded] = layout.upper[bounded] + 0.5  # the bowl's best beyond a limit
    search = LocalSearch(bowl(outside, scale), skeleton, np.random.default_rng(0), 200, 6)
    steps = np.full(len(start), 0.05)
    found = search.refine(start, steps, 2400)
    assert np.all(found >= layout.lower) and np.all(found <= layout.upper)
    assert abs(found[bounded] - layout.upper[bounded]) < 0.02  # pressed to the limit
    free = np.arange(len(start)) != bounded
    assert np.abs(found - target)[free].mean() < 0.5 * np.abs(start - target)[free].mean()


def test_the_refinement_keeps_the_start_unless_beaten():
    skeleton, start, _, _ = setup()
    search = LocalSearch(lambda x: -np.abs(x - start).sum(axis=1), skeleton,
                         np.random.default_rng(1), 200, 6)
    np.testing.assert_array_equal(search.refine(start, np.full(len(start), 0.05), 480),
                                  start)
