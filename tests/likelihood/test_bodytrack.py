"""bodytrack's likelihood on its real frame: kernel equals the plain version, and the
reference pose scores better than poses perturbed by the σ of PoseParameters.txt."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.body.skeletons import BODYTRACK_ORDER
from pfmocap.io.bodytrack import read_pose_parameters, read_poses
from pfmocap.io.session import load_session
from pfmocap.likelihood.bodytrack import (
    EDGE_BITS,
    MASK_SHIFT,
    BodytrackLikelihood,
    bodytrack_edge_map,
    log_likelihood_reference,
    lookup_maps,
)
from pfmocap.vision.observation import observe


@pytest.fixture(scope="module")
def setup(shared_data):
    folder = shared_data / "bodytrack" / "sequenceB_1"
    session = load_session(folder)
    model = load_body_model("bodytrack", folder / "BodyShapeParameters.txt")
    likelihood = BodytrackLikelihood(model, model.default_shape(), session.cameras)
    observation = observe(session, 0)
    reference = read_poses(shared_data / "bodytrack" / "reference_output" /
                           "poses_4000p_5l.txt")[0]
    sigma = read_pose_parameters(folder / "PoseParameters.txt").sigma[BODYTRACK_ORDER].copy()
    sigma[:3] /= 1000.0  # mm → m
    return likelihood, observation, reference, sigma


def test_edge_map_by_hand():
    image = np.zeros((30, 30), np.uint8)
    image[:, 15:] = 100  # a step: gradient 50 on columns 14, 15 (2500 ≥ 16), blurred by 7 taps
    edges = bodytrack_edge_map(image)
    assert edges[15, 14] == edges[15, 15] > 70 and edges[15, 5] == 0 and edges[0].max() == 0
    flat = bodytrack_edge_map(np.full((30, 30), 77, np.uint8))
    assert flat.max() == 0


def test_kernel_equals_the_plain_version(setup):
    likelihood, observation, reference, sigma = setup
    rng = np.random.default_rng(0)
    states = reference + rng.normal(0.0, 1.0, (10, 31)) * sigma
    states[0] = reference
    # parts leaving the pictures: the bounds-checked loops
    states[6:10, :3] += [[1.5, 0.0, 0.0], [0.0, 1.5, 0.0], [3.0, 0.0, 0.0], [0.0, 0.0, 1.2]]
    fast = likelihood.log_likelihood(states, observation)
    edges, masks = likelihood.maps(observation)
    plain = [log_likelihood_reference(likelihood.model, likelihood.beta, likelihood.cameras,
                                      list(edges), list(masks.astype(bool)), s) for s in states]
    np.testing.assert_allclose(fast, plain, rtol=1e-12, atol=1e-12)
    assert len(set(np.round(fast, 6))) == len(fast)  # the shifted states do score differently


def test_parts_behind_or_grazing_a_camera_score_as_the_plain_version(setup):
    likelihood, observation, reference, _ = setup
    centre = likelihood.cameras[0].centre
    # the root at, just behind and beside the first camera: parts behind it, through its
    # plane and grazing it, whose projections explode
    states = np.repeat(reference[None], 4, axis=0)
    states[:, :3] = centre + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [0.2, -0.4, 0.0],
                                       [-0.5, 0.1, -0.2]])
    fast = likelihood.log_likelihood(states, observation)
    edges, masks = likelihood.maps(observation)
    plain = [log_likelihood_reference(likelihood.model, likelihood.beta, likelihood.cameras,
                                      list(edges), list(masks.astype(bool)), s) for s in states]
    np.testing.assert_allclose(fast, plain, rtol=1e-12, atol=1e-12)


def test_blocks_of_particles_in_parallel_score_as_one_block(setup):
    import numba

    from pfmocap.likelihood.bodytrack import PARALLEL_FROM
    likelihood, observation, reference, sigma = setup
    states = reference + np.random.default_rng(2).normal(0.0, 1.0, (PARALLEL_FROM + 37, 31)) * sigma
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = likelihood.log_likelihood(states, observation)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(likelihood.log_likelihood(states, observation), serial)


def test_lookup_maps_pack_edge_gap_and_mask_in_16_bits():
    edges = np.array([[[0, 255], [100, 7]]], np.uint8)
    masks = np.array([[[1, 0], [0, 1]]], np.uint8)
    packed = lookup_maps(edges, masks)
    assert packed.dtype == np.uint16
    np.testing.assert_array_equal((packed & EDGE_BITS).astype(int) ** 2,
                                  (255 - edges.astype(int)) ** 2)
    np.testing.assert_array_equal(packed >> MASK_SHIFT, masks)


def test_the_reference_pose_beats_nearly_all_perturbed_poses(setup):
    likelihood, observation, reference, sigma = setup
    rng = np.random.default_rng(1)
    perturbed = reference + rng.normal(0.0, 1.0, (500, 31)) * sigma
    scores = likelihood.log_likelihood(perturbed, observation)
    best = likelihood.log_likelihood(reference[None], observation)[0]
    assert np.mean(scores < best) >= 0.95, np.mean(scores < best)
    assert -1.0 < best < 0.0
