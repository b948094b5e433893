"""Exploration: limb guesses inside the visual hull, and arms found again."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.body.skeletons import neutral_state
from pfmocap.tracking import tracking_likelihood
from pfmocap.tracking.exploration import LimbExploration
from pfmocap.vision.hull import hull_consistent
from pfmocap.vision.observation import observe


@pytest.fixture(scope="module")
def raised_arm(synthetic_session):
    # CMU 01_01 about 0.7 s in: the right arm raised forward, clear of the body
    session = synthetic_session("01_01.bvh", frames=slice(78, 84), fps=60, noise="clean")
    return session, load_body_model("pca")


def test_the_hull_holds_the_body_and_not_the_air_beside_it(raised_arm):
    session, model = raised_arm
    observation = observe(session, 1)
    body = session.truth["positions"][1]
    beside = body + np.array([1.0, 0.0, 0.0])  # a metre to the side
    assert hull_consistent(body[:1], session.cameras, observation.masks).all()  # pelvis
    assert not hull_consistent(beside, session.cameras, observation.masks).any()
    # a camera without a mask does not object; with no masks at all, nothing does
    masks = [None] + observation.masks[1:]
    assert hull_consistent(body[:1], session.cameras, masks).all()
    assert hull_consistent(beside, session.cameras, [None] * 4).all()
    behind = session.cameras[0].centre - 0.5 * (body[0] - session.cameras[0].centre)
    assert hull_consistent(behind[None], session.cameras[:1], observation.masks[:1]).all()


def test_guesses_stay_inside_the_hull(raised_arm):
    session, model = raised_arm
    observation = observe(session, 1)
    skeleton = model.skeleton_for(session.truth["shape"])
    exploration = LimbExploration(skeleton)
    particles = np.repeat(session.truth["states"][1:2], 100, axis=0)
    every = np.arange(skeleton.layout.size)
    drawn = exploration.draw(particles, every, 60, np.random.default_rng(0), session.cameras,
                             observation.masks)
    changed = np.flatnonzero(np.any(drawn != particles, axis=1))
    assert 0 not in changed and 20 <= len(changed) <= 60  # some find no draw in the hull
    for dofs, chain in exploration.limbs:
        rows = changed[np.any(drawn[changed][:, dofs] != particles[changed][:, dofs], axis=1)]
        if rows.size == 0:
            continue
        points, _ = exploration._chain_points(drawn[rows], chain)
        assert hull_consistent(points.reshape(-1, 3), session.cameras,
                               observation.masks).all()


def test_a_hidden_arm_is_found_again(raised_arm):
    session, model = raised_arm
    truth = session.truth
    skeleton = model.skeleton_for(truth["shape"])
    observation = observe(session, 1)
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras)
    arm = skeleton.dof_indices(["r_clavicle", "r_shoulder", "r_elbow", "r_wrist"])
    hidden = truth["states"][1].copy()
    hidden[arm] = neutral_state(skeleton)[arm]  # hanging by the hip, inside the silhouette
    wrist = skeleton.joint_names.index("r_wrist")

    def wrist_error(state):
        joints = skeleton.joint_positions(np.stack([state, truth["states"][1]]))
        return np.linalg.norm(joints[0, wrist] - joints[1, wrist])

    def score(poses):
        return likelihood.log_likelihood(poses, observation)

    assert wrist_error(hidden) > 0.25
    found = LimbExploration(skeleton).recover_arm(hidden, 1, score, np.random.default_rng(0),
                                                  session.cameras, observation.masks)
    assert found is not None
    pose, found_score = found
    assert found_score > score(hidden[None])[0]
    assert wrist_error(pose) < 0.08, wrist_error(pose)
    # the left arm (not raised) finds nothing better, or nothing at all
    left = LimbExploration(skeleton).recover_arm(truth["states"][1], 0, score,
                                                 np.random.default_rng(0), session.cameras,
                                                 observation.masks)
    if left is not None:
        assert wrist_error(left[0]) < 0.05


def test_the_keypoints_place_a_lost_arm_without_the_masks(raised_arm):
    """The hidden right arm of the raised-arm frame, with 2D keypoints (the true joints
    projected, the left wrist's swapped in one camera) and no masks: the arm reaching the
    triangulated elbow and wrist is found; without keypoints nothing is tried."""
    from dataclasses import replace

    from pfmocap.vision.keypoints import JOINT_LANDMARKS

    session, model = raised_arm
    truth = session.truth
    skeleton = model.skeleton_for(truth["shape"])
    observation = observe(session, 1)
    names = skeleton.joint_names
    seen = np.zeros((len(session.cameras), 33, 3))
    for name, landmark in JOINT_LANDMARKS.items():
        for c, camera in enumerate(session.cameras):
            seen[c, landmark, :2] = camera.project(truth["positions"][1][None,
                                                   names.index(name)])[0]
            seen[c, landmark, 2] = 0.9
    seen[2, JOINT_LANDMARKS["r_wrist"], :2] += 60.0  # one camera's detection astray
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras)
    observation = replace(observation, masks=[None] * len(session.cameras), keypoints=seen)
    arm = skeleton.dof_indices(["r_clavicle", "r_shoulder", "r_elbow", "r_wrist"])
    hidden = truth["states"][1].copy()
    hidden[arm] = neutral_state(skeleton)[arm]
    wrist = names.index("r_wrist")

    def score(poses):
        return likelihood.log_likelihood(poses, observation)

    exploration = LimbExploration(skeleton)
    found = exploration.recover_arm(hidden, 1, score, np.random.default_rng(0),
                                    session.cameras, observation.masks, keypoints=seen)
    assert found is not None
    error = np.linalg.norm(skeleton.joint_positions(found[0][None])[0, wrist]
                           - truth["positions"][1, wrist])
    assert error < 0.05, error
    assert exploration.recover_arm(hidden, 1, score, np.random.default_rng(0),
                                   session.cameras, observation.masks) is None


def test_an_arm_lost_at_the_start_is_found_within_ten_frames(synthetic_session):
    """Silhouettes alone: the right arm raised forward (CMU 01_01, 1.3 s in), started
    hanging by the hip inside the torso's silhouette."""
    from pfmocap.tracking import Tracker, TrackerSettings

    session = synthetic_session("01_01.bvh", frames=slice(78, 102), fps=60, noise="clean")
    model = load_body_model("pca")
    truth = session.truth
    skeleton = model.skeleton_for(truth["shape"])
    arm = skeleton.dof_indices(["r_clavicle", "r_shoulder", "r_elbow", "r_wrist"])
    start = truth["states"][0].copy()
    start[arm] = neutral_state(skeleton)[arm]
    wrist = skeleton.joint_names.index("r_wrist")
    assert np.linalg.norm(skeleton.joint_positions(start[None])[0, wrist]
                          - truth["positions"][0, wrist]) > 0.25
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras)
    tracker = Tracker(model, truth["shape"], likelihood,
                      TrackerSettings(n_particles=150, n_layers=3, refine_evaluations=300,
                                      seed=2))
    result = tracker.track(session, start, frames=range(10), progress=False)
    errors = np.linalg.norm(result.joints[:, wrist] - truth["positions"][:10, wrist], axis=1)
    assert result.recoveries and errors[-3:].max() < 0.08, errors


def _foot_keypoints(session, skeleton, state, t):
    """Exact keypoints (C, 33, 3) of frame ``t``'s true joints and feet's landmarks."""
    from pfmocap.vision.keypoints import FOOT_SITES, landmark_positions
    from tests.vision.exact_keypoints import exact_keypoints

    names = list(FOOT_SITES)
    transforms, joints = skeleton.forward_kinematics(state[None])
    seen = exact_keypoints(session.cameras, session.truth["positions"][t][None],
                           skeleton.joint_names)[0]
    sites = landmark_positions(skeleton, transforms, joints, names)[0]
    for c, camera in enumerate(session.cameras):
        for name, pixel in zip(names, camera.project(sites), strict=True):
            seen[c, FOOT_SITES[name][1]] = (*pixel, 1.0)
    return seen


def test_the_keypoints_turn_a_foot_the_right_way(raised_arm):
    """A left foot pointing down (ankle at a limit) where the true one stands flat: the
    ankle angles reaching the heel and toe tip that the cameras agree on bring the toe
    within 3 cm of the truth; the true foot, or no keypoints, gives no candidate."""
    session, model = raised_arm
    truth = session.truth
    skeleton = model.skeleton_for(truth["shape"])
    state = truth["states"][1]
    seen = _foot_keypoints(session, skeleton, state, 1)
    exploration = LimbExploration(skeleton)
    ankle = skeleton.dof_indices(["l_ankle"])
    pointed = state.copy()
    pointed[ankle] = skeleton.layout.upper[ankle]
    toe = skeleton.joint_names.index("l_toe")
    before = np.linalg.norm(skeleton.joint_positions(pointed[None])[0, toe]
                            - truth["positions"][1, toe])
    candidate = exploration.keypoint_foot(pointed, "l", session.cameras, seen)
    assert candidate is not None
    np.testing.assert_array_equal(np.flatnonzero(candidate != pointed), ankle)
    after = np.linalg.norm(skeleton.joint_positions(candidate[None])[0, toe]
                           - truth["positions"][1, toe])
    assert before > 0.1 and after < 0.03, (before, after)
    assert exploration.keypoint_foot(state, "l", session.cameras, seen) is None
    assert exploration.keypoint_foot(pointed, "l", session.cameras, None) is None
    two = seen.copy()
    two[2:, :, 2] = 0.0  # two cameras cannot say where the foot is
    assert exploration.keypoint_foot(pointed, "l", session.cameras, two) is None


def test_the_tracker_takes_a_foot_the_keypoints_show(raised_arm, tmp_path):
    """Started with the left foot pointing down, on exact keypoints (feet's landmarks
    too), the tracker turns it within a frame and counts a recovery; with
    ``recover_feet`` off it does not."""
    import shutil

    from pfmocap.io.session import load_session
    from pfmocap.tracking import Tracker, TrackerSettings
    from pfmocap.vision.keypoints import SessionKeypoints

    session, model = raised_arm
    copy = tmp_path / "session"
    shutil.copytree(session.path, copy)
    truth = session.truth
    skeleton = model.skeleton_for(truth["shape"])
    points = np.stack([_foot_keypoints(session, skeleton, truth["states"][t], t)
                       for t in range(3)])
    SessionKeypoints(points, np.arange(3), session.cameras.names).write(
        copy / "keypoints.npz")
    session = load_session(copy)
    ankle = skeleton.dof_indices(["l_ankle"])
    start = truth["states"][0].copy()
    start[ankle] = skeleton.layout.upper[ankle]
    toe = skeleton.joint_names.index("l_toe")
    errors = {}
    for feet in (True, False):
        settings = TrackerSettings(n_particles=60, n_layers=2, refine_evaluations=0,
                                   heading_check=0, recover_arms=False, recover_feet=feet)
        tracker = Tracker(model, truth["shape"], tracking_likelihood(
            model, truth["shape"], session.cameras), settings)
        result = tracker.track(session, start, frames=range(2), progress=False)
        best = skeleton.joint_positions(result.best)[:, toe]
        errors[feet] = np.linalg.norm(best - truth["positions"][:2, toe], axis=1)
        assert (0 in result.recoveries) is feet
    assert errors[True][0] < 0.04 and errors[False][0] > 0.08, errors
