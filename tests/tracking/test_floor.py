"""The floor prior: the ring chain's lowest point against the mesh's, and the prior's shape."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.body.skeletons import neutral_state
from pfmocap.tracking.floor import FLOOR_SIGMA, FloorContact


@pytest.fixture(scope="module")
def body():
    model = load_body_model("pca")
    beta = np.zeros(model.n_shape)
    beta[:3] = (1.0, -0.5, 0.8)
    skeleton = model.skeleton_for(beta)
    return model, beta, skeleton, FloorContact(model.ring_chain(beta), skeleton)


def _poses(skeleton, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    states = np.repeat(neutral_state(skeleton)[None], n, axis=0)
    states[:, 3:] += rng.normal(0.0, 0.25, (n, states.shape[1] - 3))
    layout = skeleton.layout
    return np.clip(states, layout.lower, layout.upper)


def test_the_lowest_ring_point_is_the_meshs_within_15_mm(body):
    model, beta, skeleton, floor = body
    states = _poses(skeleton, 12)
    above_mesh = floor.lowest(states) - model.vertices(beta, states)[..., 2].min(axis=1)
    assert np.all(np.abs(above_mesh) < 0.015)
    assert 0.0 < np.mean(above_mesh) < 0.01  # rings are cross-sections: a little above


def test_raising_the_body_raises_its_lowest_point_alike(body):
    _, _, skeleton, floor = body
    states = _poses(skeleton, 5, seed=1)
    raised = states.copy()
    raised[:, 2] += 0.137
    np.testing.assert_allclose(floor.lowest(raised), floor.lowest(states) + 0.137, atol=1e-12)


def test_standing_costs_both_ways_and_free_feet_only_below(body):
    _, _, skeleton, floor = body
    state = neutral_state(skeleton)
    on_floor = state.copy()
    on_floor[2] -= floor.lowest(state[None])[0]
    offsets = np.array([-2.0, -1.0, 0.0, 1.0, 2.0]) * FLOOR_SIGMA
    states = np.repeat(on_floor[None], len(offsets), axis=0)
    states[:, 2] += offsets
    np.testing.assert_allclose(floor.log_prior(states), [-2.0, -0.5, 0.0, -0.5, -2.0],
                               atol=1e-9)
    model, beta = body[:2]
    free = FloorContact(model.ring_chain(beta), skeleton, standing=False)
    np.testing.assert_allclose(free.log_prior(states), [-2.0, -0.5, 0.0, 0.0, 0.0], atol=1e-9)
