"""The pose posterior: the likelihood plus the priors, and the tracker's model on smc."""

import numpy as np

from pfmocap.body import load_body_model
from pfmocap.evaluate import motion_errors
from pfmocap.likelihood import tracking_likelihood
from pfmocap.smc import AnnealedParticleFilter
from pfmocap.tracking.collisions import SelfIntersection
from pfmocap.tracking.motion import RandomWalk
from pfmocap.tracking.posterior import PoseModel, PosePosterior
from pfmocap.vision.observation import observe


def test_the_score_is_the_likelihood_plus_the_priors(synthetic_session):
    session = synthetic_session(frames=slice(0, 16), fps=30, noise="clean")
    model = load_body_model("pca")
    truth = session.truth
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras)
    skeleton = likelihood.skeleton
    observation = observe(session, 1)
    poses = truth["states"][1] + np.random.default_rng(0).normal(
        0.0, 0.05, (6, skeleton.layout.size))
    plain = likelihood.log_likelihood(poses, observation)
    np.testing.assert_array_equal(PosePosterior(likelihood).score(poses, observation), plain)
    collisions = SelfIntersection(skeleton)
    with_prior = PosePosterior(likelihood, collisions).score(poses, observation)
    np.testing.assert_allclose(with_prior, plain + collisions.penalty(poses))
    coarse = likelihood.at_level(3)
    np.testing.assert_array_equal(PosePosterior(likelihood).score(poses, observation, coarse),
                                  coarse.log_likelihood(poses, observation))


def test_the_floor_and_the_likelihood_share_one_kinematics(synthetic_session, monkeypatch):
    from pfmocap.body.skeleton import Skeleton
    from pfmocap.likelihood.keypoints import WithKeypoints
    from pfmocap.tracking.floor import FloorContact

    session = synthetic_session(frames=slice(0, 16), fps=30, noise="clean")
    model = load_body_model("pca")
    truth = session.truth
    image = tracking_likelihood(model, truth["shape"], session.cameras, keypoints=False)
    observation = observe(session, 1)
    rng = np.random.default_rng(1)  # keypoints anywhere in the pictures, all seen
    observation.keypoints = np.concatenate(
        [rng.uniform(100, 400, (len(session.cameras), 33, 2)),
         np.ones((len(session.cameras), 33, 1))], axis=2)
    poses = truth["states"][1] + np.random.default_rng(0).normal(
        0.0, 0.05, (6, image.skeleton.layout.size))
    for likelihood in (image, WithKeypoints(image)):
        # the tracker's floor is on a skeleton of its own, of the same bones
        for skeleton in (likelihood.skeleton, model.skeleton_for(truth["shape"])):
            floor = FloorContact(likelihood.chain, skeleton)
            apart = likelihood.log_likelihood(poses, observation) + floor.log_prior(poses)
            calls = []

            def counted(self, states, calls=calls, kinematics=Skeleton.forward_kinematics):
                calls.append(1)
                return kinematics(self, states)

            monkeypatch.setattr(Skeleton, "forward_kinematics", counted)
            together = PosePosterior(likelihood, floor=floor).score(poses, observation)
            monkeypatch.undo()
            np.testing.assert_array_equal(together, apart)
            assert len(calls) == 1
    other = FloorContact(image.chain, model.skeleton_for(truth["shape"] * 0.0 + 0.5))
    np.testing.assert_array_equal(PosePosterior(image, floor=other).score(poses, observation),
                                  image.log_likelihood(poses, observation)
                                  + other.log_prior(poses))  # other bones: their own


def test_smcs_annealed_filter_tracks_with_the_pose_model(synthetic_session):
    """smc.AnnealedParticleFilter, knowing nothing of bodies, runs the tracker's model on
    8 frames (0.8 s) of a synthetic walk and follows it: nearer the truth than the first
    pose held still."""
    session = synthetic_session(frames=slice(240, 336), fps=10, noise="clean", seed=2)
    model = load_body_model("pca")
    truth = session.truth
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras)
    motion = RandomWalk(likelihood.skeleton, session.fps, 0.5)
    pose_model = PoseModel(motion, PosePosterior(likelihood), truth["states"][0])
    frames = list(range(session.n_frames))
    result = AnnealedParticleFilter(pose_model, 200, n_layers=4, noise_std=motion.sigma,
                                    bounds=pose_model.bounds(), seed=0).run(
        [observe(session, t) for t in frames])
    names = likelihood.skeleton.joint_names
    tracked = motion_errors(likelihood.skeleton.joint_positions(result.mean),
                            truth["positions"][frames], names)["mpjpe_mm"]
    held = likelihood.skeleton.joint_positions(np.repeat(truth["states"][:1], len(frames), 0))
    still = motion_errors(held, truth["positions"][frames], names)["mpjpe_mm"]
    # measured 138 mm against 255: the whole body annealed at once, 200 particles, not the
    # tracker's hierarchy, refinement and recoveries
    assert tracked < 0.7 * still, (tracked, still)
