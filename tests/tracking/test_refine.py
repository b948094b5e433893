"""The last refinement of a frame's pose: separable CMA-ES on a finer likelihood."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.evaluate import joint_errors_mm
from pfmocap.likelihood.silhouette_edge import SilhouetteEdgeLikelihood, SilhouetteEdgeSettings
from pfmocap.tracking import Tracker, TrackerSettings
from pfmocap.tracking.motion import RandomWalk
from pfmocap.tracking.refine import POPULATION, refine_pose
from pfmocap.vision.observation import observe


def bowl(target, widths):
    """A batched concave quadratic with its top at ``target``."""
    return lambda x: -np.sum(((np.atleast_2d(x) - target) / widths) ** 2, axis=1)


def test_the_refinement_climbs_a_bowl_and_keeps_to_the_limits():
    rng = np.random.default_rng(0)
    d = 12
    target, widths = rng.normal(0.0, 1.0, d), np.geomspace(0.1, 2.0, d)
    lower, upper = np.full(d, -5.0), np.full(d, 5.0)
    upper[0] = target[0] - 0.5  # the top of the bowl beyond one limit
    start = np.zeros(d)
    pose, before, after = refine_pose(bowl(target, widths), start, widths, lower, upper,
                                      3000, seed=1)
    assert before == pytest.approx(bowl(target, widths)(start)[0])
    assert after == pytest.approx(bowl(target, widths)(pose)[0]) and after > before
    assert np.all(pose >= lower) and np.all(pose <= upper)
    assert pose[0] == pytest.approx(upper[0], abs=0.02)  # pressed against the limit
    free = np.arange(1, d)
    assert np.all(np.abs(pose[free] - target[free]) < 0.05 * widths[free] + 1e-3)


def test_the_start_is_kept_unless_beaten():
    d = 5
    top = bowl(np.zeros(d), np.ones(d))
    lower, upper = np.full(d, -1.0), np.full(d, 1.0)
    pose, before, after = refine_pose(top, np.zeros(d), np.ones(d), lower, upper, 500, seed=2)
    np.testing.assert_array_equal(pose, np.zeros(d))
    assert before == after == 0.0
    start = np.full(d, 0.3)  # fewer evaluations than one generation: no search
    pose, before, after = refine_pose(top, start, np.ones(d), lower, upper,
                                      POPULATION - 1, seed=2)
    np.testing.assert_array_equal(pose, start)
    assert before == after


@pytest.fixture(scope="module")
def frame(synthetic_session):
    session = synthetic_session(frames=slice(0, 3), fps=30, noise="clean", seed=1,
                                shape_seed=5)
    model = load_body_model("pca")
    likelihood = SilhouetteEdgeLikelihood(model, session.truth["shape"], session.cameras,
                                          SilhouetteEdgeSettings(level=2))
    return session, model, likelihood


def test_at_level_is_the_same_likelihood_at_another_level(frame):
    session, model, likelihood = frame
    observation = observe(session, 0)
    fine = likelihood.at_level(1)
    assert fine.settings.level == 1 and fine.chain is likelihood.chain
    fresh = SilhouetteEdgeLikelihood(model, session.truth["shape"], session.cameras,
                                     SilhouetteEdgeSettings(level=1))
    poses = session.truth["states"][:1] + np.random.default_rng(3).normal(0.0, 0.02, (4, 43))
    np.testing.assert_allclose(fine.log_likelihood(poses, observation),
                               fresh.log_likelihood(poses, observation), rtol=1e-12)


def test_the_tracker_refines_a_disturbed_pose_towards_the_truth(frame):
    """From the true pose disturbed by twice the motion model's σ, the refinement at level
    1 brings the joints nearer the truth, and the whole cloud moves with the mean."""
    session, model, likelihood = frame
    truth = session.truth
    tracker = Tracker(model, truth["shape"], likelihood, TrackerSettings(seed=4))
    assert tracker.fine_likelihood.settings.level == 1
    finer = Tracker(model, truth["shape"], likelihood.at_level(0))  # never coarser
    assert finer.fine_likelihood.settings.level == 0
    motion = RandomWalk(tracker.skeleton, session.fps, 0.5)
    rng = np.random.default_rng(5)
    true_joints = tracker.skeleton.joint_positions(truth["states"][:1])
    errors = []
    for _ in range(3):
        disturbed = truth["states"][0] + 2.0 * motion.sigma * rng.normal(0.0, 1.0, 43)
        particles = disturbed + 0.2 * motion.sigma * rng.normal(0.0, 1.0, (30, 43))
        weights = np.full(30, 1.0 / 30)
        mean = weights @ particles
        moved, same_weights, best = tracker._refine(particles, weights, particles[0], motion,
                                                    observe(session, 0), rng)
        assert same_weights is weights
        shift = moved - particles
        inside = np.all((moved > tracker.skeleton.layout.lower)
                        & (moved < tracker.skeleton.layout.upper), axis=1)
        np.testing.assert_allclose(shift[inside], np.broadcast_to(best - mean,
                                                                  shift[inside].shape),
                                   atol=1e-12)
        before = joint_errors_mm(tracker.skeleton.joint_positions(mean[None]), true_joints)
        after = joint_errors_mm(tracker.skeleton.joint_positions(best[None]), true_joints)
        errors.append((before.mean(), after.mean()))
    errors = np.array(errors)
    # three draws with each of three seeds: 64–108 mm before, 14–31 after
    assert np.all(errors[:, 1] < 0.5 * errors[:, 0]), errors


def test_bad_refinement_settings_are_refused(frame):
    from pfmocap.errors import InputError

    session, model, likelihood = frame
    with pytest.raises(InputError, match="refine_evaluations"):
        Tracker(model, session.truth["shape"], likelihood,
                TrackerSettings(refine_evaluations=-1))
    with pytest.raises(InputError, match="refine_step"):
        Tracker(model, session.truth["shape"], likelihood, TrackerSettings(refine_step=0.0))
    with pytest.raises(InputError, match="refine_population"):
        Tracker(model, session.truth["shape"], likelihood, TrackerSettings(refine_population=3))


def test_the_refinement_scores_generations_of_the_population_asked(frame):
    session, model, likelihood = frame
    truth = session.truth
    tracker = Tracker(model, truth["shape"], likelihood,
                      TrackerSettings(refine_evaluations=40, refine_population=8))
    sizes = []
    fine = tracker.fine_likelihood
    score = fine.log_likelihood
    fine.log_likelihood = lambda poses, observation: (sizes.append(len(poses)),
                                                      score(poses, observation))[1]
    motion = tracker.state_space_model(session.fps, truth["states"][0]).motion
    particles = np.repeat(truth["states"][:1], 6, axis=0)
    tracker._refine(particles, np.full(6, 1 / 6), particles[0], motion, observe(session, 0),
                    np.random.default_rng(0))
    assert sizes == [1] + [8] * 5  # the start, then whole generations until 40 are spent
