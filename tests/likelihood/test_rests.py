"""The rest of the body drawn once: a block of partitioned sampling's layers scores every
pose as it scores drawn whole, to the bit, whatever the rests kept (restarts, a hash shared
by two keys)."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.body.skeletons import LEFT_ARM, LEFT_LEG, RIGHT_ARM, RIGHT_LEG, TORSO
from pfmocap.likelihood import rests as rests_module
from pfmocap.likelihood.protocol import tracking_likelihood, varying
from pfmocap.likelihood.rests import moving_part
from pfmocap.likelihood.silhouette_edge import SilhouetteEdgeLikelihood
from pfmocap.vision.observation import observe


@pytest.fixture(scope="module")
def session(synthetic_session):
    return synthetic_session(frames=slice(0, 4), fps=10, noise="realistic", seed=3,
                             shape_seed=2)


@pytest.fixture(scope="module")
def likelihood(session):
    model = load_body_model("pca")
    return SilhouetteEdgeLikelihood(model, session.truth["shape"], session.cameras)


def layers(likelihood, state, group, rng, n=60, count=4):
    """A cloud round ``state``, then ``count`` layers each resampled and moved in the
    group's DOFs alone (as partitioned sampling's annealing moves them)."""
    skeleton = likelihood.skeleton
    layout = skeleton.layout
    spread = np.r_[[0.02] * 3, [0.05] * 3, [0.1] * (layout.size - 6)]
    x = layout.clip(state + rng.normal(0.0, 1.0, (n, layout.size)) * spread)
    dofs = skeleton.dof_indices(group)
    out = []
    for _ in range(count):
        x = x[rng.integers(0, n, n)]
        x[:, dofs] += rng.normal(0.0, 0.05, (n, len(dofs)))
        out.append(layout.clip(x))
    return dofs, out


@pytest.mark.parametrize("group", [LEFT_ARM + RIGHT_ARM, LEFT_LEG + RIGHT_LEG, TORSO[3:]])
def test_a_block_scores_every_layer_as_whole(session, likelihood, group):
    observation = observe(session, 0)
    dofs, clouds = layers(likelihood, session.truth["states"][0], group,
                          np.random.default_rng(1))
    whole = [likelihood.log_likelihood(x, observation) for x in clouds]
    with varying(likelihood, dofs):
        blocked = [likelihood.log_likelihood(x, observation) for x in clouds]
        assert likelihood._block is not None
        kept = len(likelihood._block_rests._slot_of)
    assert likelihood._block is None
    for a, b in zip(whole, blocked, strict=True):
        np.testing.assert_array_equal(a, b)
    assert 0 < kept <= len(clouds[0])  # the later layers drew no new rest


def test_the_keypoints_term_passes_the_block_on(session):
    model = load_body_model("pca")
    both = tracking_likelihood(model, session.truth["shape"], session.cameras)
    with varying(both, both.skeleton.dof_indices(LEFT_ARM)):
        assert both.image._block is not None


def test_rests_restart_when_full_and_stand_aside_on_a_shared_hash(session, likelihood,
                                                                  monkeypatch):
    observation = observe(session, 0)
    state = session.truth["states"][0]
    dofs, first = layers(likelihood, state, LEFT_ARM + RIGHT_ARM, np.random.default_rng(2))
    _, second = layers(likelihood, state, LEFT_ARM + RIGHT_ARM, np.random.default_rng(3))
    clouds = first + second  # the second's rests all new: past room for 64
    whole = [likelihood.log_likelihood(x, observation) for x in clouds]
    maps = likelihood.maps(observation)  # a rest: 64-bit words of each camera's rows
    rest_bytes = 8 * len(likelihood.cameras) * (maps.edge_distance.shape[1] + 2) \
        * maps.mask_bits.shape[2]
    monkeypatch.setattr(rests_module, "RESTS_BYTES", 64 * rest_bytes)
    with varying(likelihood, dofs):
        small = [likelihood.log_likelihood(x, observation) for x in clouds]
        assert likelihood._block_rests.capacity == 64
        assert len(likelihood._block_rests._slot_of) < len(first[0])  # started again
    with varying(likelihood, dofs):  # every hash alike: the keys tell them apart
        likelihood.log_likelihood(clouds[0], observation)
        likelihood._block_rests._weights[:] = 0
        shared = [likelihood.log_likelihood(x, observation) for x in clouds]
    for a, b, c in zip(whole, small, shared, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def moving_links_have_their_corners(part) -> bool:
    """Every link drawn each pose joins frusta drawn each pose (their corners computed)."""
    n_frusta = len(part.order)
    moving = part.moving[part.moving >= n_frusta] - n_frusta
    return bool((part.links[moving] < part.n_drawn).all())


def test_the_part_drawn_holds_the_moved_frusta_and_their_neighbours():
    # a chain 0-1-2-3 sharing rings, 3 linked to 4 and 4 to 5 by quadrilaterals, 5-6 sharing
    shared, links = np.array([[0, 1], [1, 2], [2, 3], [5, 6]]), np.array([[3, 4], [4, 5]])
    moved = np.zeros(7, dtype=bool)
    moved[3] = True
    part = moving_part(moved, shared, links)
    assert sorted(part.order[:part.n_drawn]) == [2, 3, 4]
    # then 1, whose ring 2 shares: 2's chord there takes the mean of their directions
    assert part.n_directed == 4 and part.order[3] == 1
    assert sorted(part.order[part.moving[part.moving < 7]]) == [2, 3, 4]
    assert list(part.moving[part.moving >= 7]) == [7]  # link 3-4 drawn each pose, 4-5 not
    assert sorted(part.order[part.resting[part.resting < 7]]) == [0, 1, 5, 6]
    assert moving_links_have_their_corners(part)
    renumbered = {tuple(sorted(part.order[pair])) for pair in part.shared}
    assert renumbered == {(0, 1), (1, 2), (2, 3), (5, 6)}  # the new numbering keeps them
    moved[:] = True
    assert moving_part(moved, shared, links) is None  # all of it: drawn whole


@pytest.mark.parametrize("stations", [2, 5])
def test_every_group_of_chains_coarse_and_fine_scores_as_whole(session, stations):
    """One frustum a segment (stations=2: a frustum linked at both ends) and the default."""
    import numba

    model = load_body_model("pca")
    beta = model.default_shape()  # (the session's shape: a two-station wrist meets no mesh)
    likelihood = SilhouetteEdgeLikelihood(model, beta, session.cameras,
                                          chain=model.ring_chain(beta, stations=stations))
    observation = observe(session, 0)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)  # stale corners showed on one thread
        for group in (TORSO[3:], LEFT_ARM, RIGHT_LEG, LEFT_ARM + RIGHT_ARM):
            dofs, clouds = layers(likelihood, session.truth["states"][0], group,
                                  np.random.default_rng(4), n=20, count=2)
            whole = [likelihood.log_likelihood(x, observation) for x in clouds]
            with varying(likelihood, dofs):
                if likelihood._block is not None:
                    assert moving_links_have_their_corners(likelihood._block[1])
                blocked = [likelihood.log_likelihood(x, observation) for x in clouds]
            for a, b in zip(whole, blocked, strict=True):
                np.testing.assert_array_equal(a, b)
    finally:
        numba.set_num_threads(threads)
