"""The silhouette+edge likelihood on a synthetic session: kernel against the plain version,
the true pose against poses 30 mm or more away, the fall-off along lines, missing masks,
and the links between frusta against the mesh's own silhouettes."""

import dataclasses

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.likelihood.silhouette_edge import (
    SilhouetteEdgeLikelihood,
    level_pixels,
    log_likelihood_reference,
    silhouette_quads,
)
from pfmocap.vision.observation import Observation, observe
from pfmocap.vision.raster import intersection_over_union, rasterise, rasterise_quads_numpy


@pytest.fixture(scope="module")
def session(synthetic_session):
    return synthetic_session(frames=slice(0, 60), fps=10, noise="realistic", seed=3,
                             shape_seed=2)


@pytest.fixture(scope="module")
def likelihood(session):
    model = load_body_model("pca")
    return SilhouetteEdgeLikelihood(model, session.truth["shape"], session.cameras)


def perturbed(likelihood, state, rng, n, scale=1.0):
    layout = likelihood.skeleton.layout
    sd = scale * np.r_[[0.01] * 3, [0.02] * 3, [0.05] * (layout.size - 6)]
    return layout.clip(state + rng.normal(0.0, 1.0, (n, layout.size)) * sd)


def test_level_pixels_keep_pixel_centres():
    np.testing.assert_allclose(level_pixels(np.array([[0.5, 2.5], [4.5, 6.5]]), 1),
                               [[0.0, 1.0], [2.0, 3.0]])


def test_kernel_equals_the_plain_version(session, likelihood):
    rng = np.random.default_rng(0)
    observation = observe(session, 2)
    states = perturbed(likelihood, session.truth["states"][2], rng, 5, scale=2.0)
    fast = likelihood.log_likelihood(states, observation)
    maps = likelihood.maps(observation)
    plain = [log_likelihood_reference(likelihood.model, likelihood.beta, likelihood.cameras,
                                      maps, s, likelihood.settings) for s in states]
    np.testing.assert_allclose(fast, plain, rtol=1e-10)


def test_threads_score_as_one_thread_does(session, likelihood):
    """The batch split between threads (each its own scratch) gives the serial scores to
    the bit, whatever the split (an odd count, fewer poses than threads included)."""
    import numba

    observation = observe(session, 2)
    states = perturbed(likelihood, session.truth["states"][2], np.random.default_rng(5), 37)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = likelihood.log_likelihood(states, observation)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        if numba.get_num_threads() < 2:
            pytest.skip("one thread on this machine: nothing to split")
        threaded = likelihood.log_likelihood(states, observation)
        single = likelihood.log_likelihood(states[:1], observation)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(threaded, serial)
    np.testing.assert_array_equal(single, serial[:1])


@pytest.mark.parametrize("level", [0, 2, 3])
def test_poses_alike_but_a_part_score_as_they_do_alone(session, likelihood, level):
    """A batch varied in one limb, in the neck and head, or not at all draws the rest of
    the body once (``_part_alike``) and scores each pose as it scores alone, to the bit;
    a batch varied everywhere is drawn pose by pose."""
    from pfmocap.body.skeletons import LIMBS, TORSO

    at_level = likelihood.at_level(level)
    skeleton = at_level.skeleton
    observation = observe(session, 2)
    state = session.truth["states"][2]
    rng = np.random.default_rng(7)
    for group in [*LIMBS, TORSO[3:], ()]:
        states = np.repeat(state[None], 12, axis=0)
        dofs = skeleton.dof_indices(group) if group else np.array([], dtype=int)
        states[:, dofs] += rng.normal(0.0, 0.4, (12, len(dofs)))
        states = skeleton.layout.clip(states)
        transforms, _ = skeleton.forward_kinematics(states)
        part = at_level._part_alike(transforms)
        assert part is not None, group
        n_frusta = at_level.chain.rings.shape[0]
        assert part.n_drawn <= 0.3 * n_frusta  # a limb's frusta and its neighbours'
        assert sorted(np.r_[part.moving, part.resting]) == list(
            range(n_frusta + len(at_level._links)))
        together = at_level.log_likelihood(states, observation)
        alone = np.concatenate([at_level.log_likelihood(s[None], observation) for s in states])
        np.testing.assert_array_equal(together, alone)
    varied = perturbed(at_level, state, rng, 12)
    assert at_level._part_alike(skeleton.forward_kinematics(varied)[0]) is None


def test_a_part_across_the_picture_edge_with_any_cap_scores_as_alone(session):
    """Poses alike but in an arm, shifted until the arm leaves some camera's picture, score
    on their rest as they do alone, to the bit, at level 1 with a cap no float32 holds."""
    from pfmocap.body.skeletons import RIGHT_ARM
    from pfmocap.likelihood.silhouette_edge import SilhouetteEdgeSettings

    model = load_body_model("pca")
    odd = SilhouetteEdgeLikelihood(model, session.truth["shape"], session.cameras,
                                   SilhouetteEdgeSettings(level=1, edge_cap_px=3.3))
    skeleton = odd.skeleton
    observation = observe(session, 2)
    rng = np.random.default_rng(11)
    dofs = skeleton.dof_indices(RIGHT_ARM)
    wrist = skeleton.joint_index("r_wrist")
    left_a_picture = False
    for shift in np.linspace(0.0, 4.0, 9):
        states = np.repeat(session.truth["states"][2][None], 12, axis=0)
        states[:, 0] += shift
        states[:, dofs] += rng.normal(0.0, 0.4, (12, len(dofs)))
        states = skeleton.layout.clip(states)
        for camera in session.cameras:
            u, v = camera.project(skeleton.joint_positions(states)[:, wrist]).T
            width, height = camera.size
            left_a_picture |= bool(((u < 0) | (u >= width) | (v < 0) | (v >= height)).any())
        assert odd._part_alike(skeleton.forward_kinematics(states)[0]) is not None
        together = odd.log_likelihood(states, observation)
        alone = np.concatenate([odd.log_likelihood(s[None], observation) for s in states])
        np.testing.assert_array_equal(together, alone)
    assert left_a_picture


def test_the_true_pose_beats_poses_30_mm_away(session, likelihood):
    rng = np.random.default_rng(1)
    skeleton = likelihood.skeleton
    for t in (0, 2, 4):
        observation = observe(session, t)
        truth = session.truth["states"][t]
        candidates = perturbed(likelihood, truth, rng, 600)
        error = np.linalg.norm(skeleton.joint_positions(candidates)
                               - skeleton.joint_positions(truth[None]), axis=-1).mean(axis=1)
        far = candidates[error >= 0.030]
        assert len(far) > 200
        best = likelihood.log_likelihood(truth[None], observation)[0]
        assert np.mean(likelihood.log_likelihood(far, observation) < best) >= 0.99


def test_the_score_falls_off_smoothly_along_lines(session, likelihood):
    rng = np.random.default_rng(2)
    observation = observe(session, 3)
    truth = session.truth["states"][3]
    ends = perturbed(likelihood, truth, rng, 20, scale=2.0)
    steps = np.linspace(0.0, 1.0, 11)
    mean = np.array([likelihood.log_likelihood(truth + a * (ends - truth), observation).mean()
                     for a in steps])
    assert np.all(np.diff(mean) < 0), mean


def test_a_camera_without_a_mask_contributes_nothing(session, likelihood):
    observation = observe(session, 1)
    states = perturbed(likelihood, session.truth["states"][1], np.random.default_rng(3), 4)
    masks = list(observation.masks)
    masks[2] = None
    partial = Observation(1, observation.images, masks)
    with_all = likelihood.log_likelihood(states, observation)
    without = likelihood.log_likelihood(states, partial)
    assert np.all(np.isfinite(without)) and np.all(without > with_all)


def test_links_close_the_cracks_between_frusta(session, likelihood):
    """Against the posed mesh's silhouette (level 0): with the links the ring chain leaves
    fewer of its pixels uncovered in every camera (over all, a twentieth fewer or more)
    and overlaps it more."""
    model, beta = likelihood.model, likelihood.beta
    state = session.truth["states"][2]
    chain = model.ring_chain(beta)
    assert len(chain.links) > 0
    unlinked = dataclasses.replace(chain, links=np.zeros((0, 2), dtype=np.int64))
    transforms, _ = likelihood.skeleton.forward_kinematics(state[None])
    vertices = model.vertices(beta, state[None])[0]
    missed = np.zeros(2)
    for camera in session.cameras:
        mesh = rasterise(camera.project(vertices), model.faces, camera.size).astype(bool)
        linked, bare = (rasterise_quads_numpy(silhouette_quads(c, transforms[0], camera)
                                              .reshape(-1, 4, 2), camera.size)
                        for c in (chain, unlinked))
        here = np.array([(mesh & ~linked).sum(), (mesh & ~bare).sum()])
        assert here[0] < here[1]
        assert intersection_over_union(linked, mesh) > intersection_over_union(bare, mesh)
        missed += here
    assert missed[0] <= 0.95 * missed[1]


def test_another_shape_scores_as_its_own_likelihood(session, likelihood):
    # the initialiser's shape searches build each shape's likelihood from one a level
    from pfmocap.body.rings import LinearRings
    from pfmocap.likelihood import tracking_likelihood

    model, truth = likelihood.model, session.truth
    observation = observe(session, 2)
    observation.keypoints = np.concatenate(  # some keypoints, for the keypoint term's skeleton
        [np.random.default_rng(0).uniform(100, 400, (len(session.cameras), 33, 2)),
         np.ones((len(session.cameras), 33, 1))], axis=2)
    poses = perturbed(likelihood, truth["states"][2], np.random.default_rng(5), 8)
    other = truth["shape"].copy()
    other[:3] += (0.6, -0.4, 0.3)
    rings = LinearRings(model, 4)
    for chain in (None, rings.at(other)):
        built = tracking_likelihood(model, other, session.cameras, 2, chain=chain)
        derived = tracking_likelihood(model, truth["shape"], session.cameras, 2).with_shape(
            other, chain)
        np.testing.assert_array_equal(derived.log_likelihood(poses, observation),
                                      built.log_likelihood(poses, observation))
        assert derived.term.skeleton is derived.skeleton
    # the likelihood it came from keeps its own shape
    np.testing.assert_array_equal(likelihood.with_shape(other).beta, other)
    assert not np.array_equal(likelihood.beta, other)
