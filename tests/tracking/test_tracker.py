"""The tracker on a short synthetic session, from the true first pose."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.errors import InputError
from pfmocap.evaluate import motion_errors
from pfmocap.tracking import Tracker, TrackerSettings
from pfmocap.vision.observation import observe
from tests.tracking.resuming import stopped_then_resumed

REFINE = 480  # the last refinement's evaluations a frame (default 3,000: most of the time)


@pytest.mark.parametrize("strategy,self_intersection", [("hierarchical", False),
                                                        ("annealed", False), ("sir", False),
                                                        ("hierarchical", True)])
def test_tracking_stays_on_the_motion(setup, strategy, self_intersection):
    session, model, likelihood = setup
    truth = session.truth
    errors = []
    for seed in range(3):  # one short run can lose a limb: the median of three
        tracker = Tracker(model, truth["shape"], likelihood,
                          TrackerSettings(strategy=strategy, n_particles=150, n_layers=3,
                                          self_intersection=self_intersection, seed=seed,
                                          refine_evaluations=REFINE))
        result = tracker.track(session, truth["states"][0], progress=False)
        n = session.n_frames
        assert result.states.shape == (n, model.skeleton.layout.size)
        assert result.joints.shape == (n, 21, 3) and result.spread_mm.shape == (n, 21)
        assert np.all(np.isfinite(result.log_likelihood)) and np.all(result.ess >= 1)
        errors.append(motion_errors(result.joints, truth["positions"],
                                    model.skeleton.joint_names)["mpjpe_mm"])
        if self_intersection:  # the truth never collides, nor should the estimates
            assert not tracker.collisions.collides(truth["states"]).any()
            assert tracker.collisions.collides(result.states).mean() < 0.1
    # standing still in the first pose: the error tracking must beat by far
    still = np.repeat(truth["positions"][:1], n, axis=0)
    baseline = motion_errors(still, truth["positions"], model.skeleton.joint_names)["mpjpe_mm"]
    # hierarchical, seeds 0–2: 25.0, 33.3, 31.0 mm against 46 (refinement of 480; with
    # 3,000, seeds 0–4: 29.0–50.7, median 31.3)
    bound = 0.9 if self_intersection else 0.8
    assert np.median(errors) < bound * baseline, (errors, baseline)


def test_bad_settings_are_refused(setup):
    session, model, likelihood = setup
    with pytest.raises(InputError, match="strategy"):
        Tracker(model, session.truth["shape"], likelihood, TrackerSettings(strategy="magic"))
    with pytest.raises(InputError, match="explore"):
        Tracker(model, session.truth["shape"], likelihood, TrackerSettings(explore=1.5))
    tracker = Tracker(model, session.truth["shape"], likelihood)
    with pytest.raises(InputError, match="initial state"):
        tracker.track(session, np.zeros(3), progress=False)


def test_an_interrupted_run_resumes_where_it_stopped(setup, tmp_path):
    session, model, likelihood = setup
    truth = session.truth
    settings = TrackerSettings(strategy="annealed", n_particles=60, n_layers=2, seed=3)
    whole = Tracker(model, truth["shape"], likelihood, settings).track(
        session, truth["states"][0], progress=False)
    resumed = stopped_then_resumed(Tracker(model, truth["shape"], likelihood, settings),
                                   session, truth["states"][0], range(session.n_frames), 4,
                                   tmp_path / "checkpoint.npz")
    np.testing.assert_array_equal(resumed.states, whole.states)
    np.testing.assert_array_equal(resumed.ess, whole.ess)


def test_exploration_redraws_one_limb_of_a_share_of_the_particles(setup):
    session, model, likelihood = setup
    tracker = Tracker(model, session.truth["shape"], likelihood, TrackerSettings(explore=0.2))
    layout = tracker.skeleton.layout
    particles = np.repeat(session.truth["states"][:1], 200, axis=0)
    arms = [dofs for dofs, _ in tracker.exploration.limbs[:2]]
    group = tracker.skeleton.dof_indices(["l_clavicle", "l_shoulder", "l_elbow", "l_wrist",
                                          "r_clavicle", "r_shoulder", "r_elbow", "r_wrist"])
    # without masks: any uniform draw within the limits
    explored = tracker.exploration.draw(particles, group, 40, np.random.default_rng(0))
    changed = np.abs(explored - particles) > 0
    assert changed.any(axis=1).sum() == 40 and not changed[0].any()  # the best stays
    assert not changed[:, np.setdiff1d(np.arange(layout.size), np.concatenate(arms))].any()
    for row in np.flatnonzero(changed.any(axis=1)):  # one whole limb each
        limbs = [limb for limb in arms if changed[row, limb].all()]
        assert len(limbs) == 1 and changed[row].sum() == len(limbs[0])
    lower, upper = np.broadcast_to(layout.lower, changed.shape), np.broadcast_to(
        layout.upper, changed.shape)
    assert (explored[changed] >= lower[changed]).all()
    assert (explored[changed] <= upper[changed]).all()
    np.testing.assert_array_equal(
        tracker.exploration.draw(particles, group, 0, np.random.default_rng(0)), particles)


def test_the_coupling_stage_anneals_root_spine_and_hips_together(setup):
    """After the three groups, ``coupling_layers`` more batches per frame, each moving
    only the COUPLED joints' DOFs of particles resampled from the legs' last batch."""
    from pfmocap.tracking.tracker import COUPLED

    session, model, likelihood = setup
    batches = []

    class Recording:  # a pose likelihood (likelihood.protocol) that keeps what it scored
        cameras, level = likelihood.cameras, 0

        def log_likelihood(self, poses, observation):
            batches.append(np.array(poses))
            return likelihood.log_likelihood(poses, observation)

        def at_level(self, level):
            return self

    settings = TrackerSettings(n_particles=40, n_layers=2, coupling_layers=2, explore=0.0,
                               recover_arms=False)
    tracker = Tracker(model, session.truth["shape"], Recording(), settings)
    tracker.track(session, session.truth["states"][0], frames=range(2), progress=False)
    searched = [b for b in batches if len(b) == 40]
    assert len(searched) == 2 * (3 * 2 + 2)  # per frame: 3 groups × 2 layers, then 2
    coupled = tracker.skeleton.dof_indices(COUPLED)
    others = np.setdiff1d(np.arange(tracker.skeleton.layout.size), coupled)
    legs, first, second = searched[5], searched[6], searched[7]
    rows = {tuple(row) for row in legs[:, others]}
    for batch in (first, second):
        assert all(tuple(row) in rows for row in batch[:, others])  # only resampled
    assert not np.allclose(second[:, coupled], first[:, coupled])  # the coupled DOFs move
    untouched = Tracker(model, session.truth["shape"], Recording(),
                        TrackerSettings(n_particles=40, n_layers=2, coupling_layers=0,
                                        explore=0.0, recover_arms=False))
    batches.clear()
    untouched.track(session, session.truth["states"][0], frames=range(1), progress=False)
    assert len([b for b in batches if len(b) == 40]) == 3 * 2
    with pytest.raises(InputError, match="coupling_layers"):
        Tracker(model, session.truth["shape"], likelihood, TrackerSettings(coupling_layers=-1))


class FlatLikelihood:
    """Every pose alike: what moves the particles is the motion model alone."""

    kind, level = "flat", 0

    def __init__(self, cameras) -> None:
        self.cameras = cameras

    def log_likelihood(self, poses, observation):
        return np.zeros(len(poses))

    def at_level(self, level):
        return self


def test_the_root_follows_the_masks_centroid(synthetic_session):
    from pfmocap.tracking.centroids import triangulate_mask_centres
    from pfmocap.vision.observation import observe

    session = synthetic_session(frames=slice(240, 360), fps=20, noise="clean", seed=2)
    model = load_body_model("pca")
    truth = session.truth
    walked = np.linalg.norm(truth["states"][-1, :3] - truth["states"][0, :3])
    assert walked > 0.3  # the subject walks; standing still would prove nothing
    centres = np.array([triangulate_mask_centres(session, observe(session, t))
                        for t in range(session.n_frames)])
    ends = {}
    for follow in (False, True):
        tracker = Tracker(model, truth["shape"], FlatLikelihood(session.cameras),
                          TrackerSettings(strategy="annealed", n_particles=40, n_layers=1,
                                          follow_centroid=follow, recover_arms=False,
                                          explore=0.0))
        result = tracker.track(session, truth["states"][0], progress=False)
        ends[follow] = np.linalg.norm(result.states[-1, :3] - truth["states"][-1, :3])
        if follow:  # each frame's root moved as the centroid did, give or take the noise
            moved = result.states[:, :3] - result.states[0, :3]
            np.testing.assert_allclose(moved, centres - centres[0], atol=0.05)
    # starting to walk, the body's centroid runs ahead of the pelvis (0.89 m against 0.66
    # here), so the root is not where the truth is, only much nearer it
    assert ends[True] < 0.5 * ends[False] and ends[False] > 0.5, ends


def test_the_floor_option_costs_only_poses_below_the_floor(setup):
    session, model, likelihood = setup
    truth = session.truth
    plain = Tracker(model, truth["shape"], likelihood)
    floored = Tracker(model, truth["shape"], likelihood, TrackerSettings(floor=True))
    assert plain.floor is None
    observation = observe(session, 0)
    poses = np.repeat(truth["states"][:1], 3, axis=0)
    poses[:, 2] += floored.floor.sigma - floored.floor.lowest(poses[:1])[0]  # σ above
    poses[1, 2] -= 2.0 * floored.floor.sigma  # σ below
    poses[2, 2] -= 3.0 * floored.floor.sigma  # 2σ below
    difference = floored._score(poses, observation) - plain._score(poses, observation)
    np.testing.assert_allclose(difference, [0.0, -0.5, -2.0], atol=1e-9)


def test_every_step_of_a_frame_is_timed(setup):
    import time

    from pfmocap.tracking import STEPS

    session, model, likelihood = setup
    truth = session.truth
    tracker = Tracker(model, truth["shape"], likelihood,
                      TrackerSettings(n_particles=60, n_layers=2, refine_evaluations=96,
                                      heading_check=2))
    started = time.perf_counter()
    result = tracker.track(session, truth["states"][0], frames=range(4), progress=False)
    wall = time.perf_counter() - started
    assert list(result.seconds) == list(STEPS) and min(result.seconds.values()) >= 0.0
    for step in ("observation", "annealing", "refinement", "arm recovery", "heading check",
                 "summary"):
        assert result.seconds[step] > 0.0, step
    # the steps are the frame: together all but the loop's own few milliseconds
    assert 0.9 * wall < sum(result.seconds.values()) <= wall
