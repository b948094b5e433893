"""The keypoints' reprojection term, against values worked out by hand."""

import numpy as np
import pytest

from pfmocap.body.skeletons import standard
from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.likelihood.keypoints import KeypointSettings, KeypointTerm, WithKeypoints
from pfmocap.vision.keypoints import (
    JOINT_LANDMARKS,
    N_LANDMARKS,
    empty_points,
    landmark_offsets,
    landmark_positions,
    landmark_sites,
)
from pfmocap.vision.observation import Observation


def facing_camera(distance: float = 4.0) -> Camera:
    """A distortion-free camera on the −y axis looking at the origin, z up."""
    R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # x right, y down
    centre = np.array([0.0, -distance, 1.0])
    K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])
    return Camera("front", (640, 480), K, np.zeros(5), R, -R @ centre)


@pytest.fixture
def setup():
    skeleton = standard()
    state = np.zeros(skeleton.layout.size)
    state[2] = 1.0
    camera = facing_camera()
    joints = skeleton.joint_positions(state[None])[0]
    keypoints = empty_points(1, 1)[0]  # (1 camera, 33, 3)
    names = skeleton.joint_names
    for joint, landmark in JOINT_LANDMARKS.items():
        keypoints[0, landmark, :2] = camera.project(joints[names.index(joint)])
        keypoints[0, landmark, 2] = 1.0
    return skeleton, state, camera, joints, keypoints


def test_exact_keypoints_cost_nothing_and_an_offset_costs_the_cauchy_loss(setup):
    skeleton, state, camera, joints, keypoints = setup
    term = KeypointTerm(skeleton, CameraRig([camera]),
                        KeypointSettings(weight=2.0, landmark_offsets=False))
    assert term.log_likelihood(state[None], keypoints)[0] == pytest.approx(0.0, abs=1e-9)
    moved = keypoints.copy()
    moved[0, JOINT_LANDMARKS["l_wrist"], 0] += 20.0  # 20 px at the wrist's depth z
    moved[0, JOINT_LANDMARKS["l_wrist"], 2] = 0.8
    z = camera.to_camera(joints[skeleton.joint_names.index("l_wrist")])[2]
    expected = -2.0 * 0.8 * np.log1p((20.0 * z / 800.0 / 0.05) ** 2)
    assert term.log_likelihood(state[None], moved)[0] == pytest.approx(expected, rel=1e-6)
    hip = keypoints.copy()
    hip[0, JOINT_LANDMARKS["r_hip"], 1] -= 10.0  # the hips' wider σ
    z = camera.to_camera(joints[skeleton.joint_names.index("r_hip")])[2]
    assert term.log_likelihood(state[None], hip)[0] == pytest.approx(
        -2.0 * np.log1p((10.0 * z / 800.0 / 0.08) ** 2), rel=1e-6)


def test_unseen_keypoints_and_frames_without_any_add_nothing(setup):
    skeleton, state, camera, _, keypoints = setup
    term = KeypointTerm(skeleton, CameraRig([camera]), KeypointSettings(landmark_offsets=False))
    far = keypoints.copy()
    far[0, :, 0] += 300.0
    far[0, :, 2] = 0.4  # below min_visibility
    assert term.log_likelihood(state[None], far)[0] == 0.0
    assert term.log_likelihood(np.stack([state, state]), None).tolist() == [0.0, 0.0]
    behind = state.copy()
    behind[1] = -6.0  # the body behind the camera: a bounded cost, not NaN
    value = term.log_likelihood(behind[None], keypoints)[0]
    assert np.isfinite(value) and value < 0
    assert keypoints.shape == (1, N_LANDMARKS, 3)
    with pytest.raises(InputError, match="keypoints of 2 cameras for a likelihood of 1"):
        term.log_likelihood(state[None], np.concatenate([keypoints, keypoints]))


def test_a_wrong_arm_scores_worse_than_the_right_one(setup):
    skeleton, state, camera, _, keypoints = setup
    term = KeypointTerm(skeleton, CameraRig([camera]))
    raised = state.copy()
    shoulder = skeleton.dof_indices(["l_shoulder"])
    raised[shoulder] += 1.2
    scores = term.log_likelihood(np.stack([state, raised]), keypoints)
    assert scores[0] > scores[1] + 1.0


def test_the_landmarks_sit_off_the_joints_and_turn_with_the_bone(setup):
    """At rest the landmark is the joint plus its offset in world axes; with the knee bent
    90° the ankle's offset turns with the shin: what was up the shin is still up the shin."""
    skeleton, state, camera, joints, keypoints = setup
    offsets = landmark_offsets()
    assert set(offsets) == set(landmark_sites())
    ankle = offsets["l_ankle"]
    assert ankle[2] > 0.02  # the detector's ankle: centimetres up the shin (learnt)
    names = skeleton.joint_names
    transforms, positions = skeleton.forward_kinematics(state[None])
    at_rest = landmark_positions(skeleton, transforms, positions, ["l_ankle", "r_wrist"])
    assert np.allclose(at_rest[0, 0], joints[names.index("l_ankle")] + ankle)
    assert np.allclose(at_rest[0, 1], joints[names.index("r_wrist")] + offsets["r_wrist"])
    bent = state.copy()
    bent[skeleton.dof_indices(["l_knee"])] = np.pi / 2
    transforms, positions = skeleton.forward_kinematics(bent[None])
    landmark = landmark_positions(skeleton, transforms, positions, ["l_ankle"])[0, 0]
    foot, knee = positions[0, names.index("l_ankle")], positions[0, names.index("l_knee")]
    up_the_shin = (knee - foot) / np.linalg.norm(knee - foot)
    assert np.dot(landmark - foot, up_the_shin) == pytest.approx(ankle[2], abs=1e-9)
    assert np.linalg.norm(landmark - foot) == pytest.approx(np.linalg.norm(ankle), abs=1e-9)
    # keypoints where the landmarks are cost nothing with the offsets, something without
    pixels = empty_points(1, 1)[0]
    rest_landmarks = landmark_positions(skeleton, *skeleton.forward_kinematics(state[None]),
                                        list(JOINT_LANDMARKS))[0]
    for k, index in enumerate(JOINT_LANDMARKS.values()):
        pixels[0, index, :2] = camera.project(rest_landmarks[k])
        pixels[0, index, 2] = 1.0
    rig = CameraRig([camera])
    assert KeypointTerm(skeleton, rig).log_likelihood(state[None], pixels)[0] == \
        pytest.approx(0.0, abs=1e-9)
    assert KeypointTerm(skeleton, rig, KeypointSettings(landmark_offsets=False)
                        ).log_likelihood(state[None], pixels)[0] < -0.5


def test_the_heels_and_toe_tips_hold_the_foots_pitch(setup):
    """Keypoints where the heels and toe tips are: a foot pitched 0.4 rad costs something
    with the feet's landmarks, nothing without (the ankle's landmark rides on the shin);
    the heel sits behind the toe joint, turned with the foot."""
    skeleton, state, camera, _, _ = setup
    sites = landmark_sites()
    names = list(sites)
    transforms, positions = skeleton.forward_kinematics(state[None])
    where = landmark_positions(skeleton, transforms, positions, names)[0]
    heel, toe = where[names.index("l_heel")], positions[0, skeleton.joint_names.index("l_toe")]
    assert 0.1 < np.linalg.norm(heel - toe) < 0.25 and heel[1] > toe[1]  # behind: +y
    pixels = empty_points(1, 1)[0]
    for k, (_, landmark) in enumerate(sites.values()):
        pixels[0, landmark, :2] = camera.project(where[k])
        pixels[0, landmark, 2] = 1.0
    pitched = state.copy()
    pitched[skeleton.dof_indices(["l_ankle"])[0]] += 0.4
    poses = np.stack([state, pitched])
    rig = CameraRig([camera])
    feet = KeypointTerm(skeleton, rig, KeypointSettings(feet=True))
    with_feet = feet.log_likelihood(poses, pixels)
    without = KeypointTerm(skeleton, rig).log_likelihood(poses, pixels)  # the default
    # one camera in front, which sees the pitch as the heel and toes moving up and down:
    # -0.87 when written
    assert with_feet[0] == pytest.approx(0.0, abs=1e-9) and with_feet[1] < -0.5
    assert without[1] == pytest.approx(without[0], abs=1e-9)
    np.testing.assert_allclose(feet.log_likelihood_reference(poses, pixels), with_feet,
                               rtol=1e-9, atol=1e-9)


class ConstantImage:
    kind = "constant"

    def __init__(self, skeleton, cameras, level=2):
        self.skeleton, self.cameras, self.level = skeleton, cameras, level

    def at_level(self, level):
        return ConstantImage(self.skeleton, self.cameras, level)

    def log_likelihood(self, states, observation):
        return np.full(len(states), -5.0)


def test_with_keypoints_adds_the_term_and_keeps_its_level(setup):
    skeleton, state, camera, _, keypoints = setup
    image = ConstantImage(skeleton, CameraRig([camera]))
    likelihood = WithKeypoints(image)
    moved = keypoints.copy()
    moved[0, :, 0] += 15.0
    observation = Observation(0, [np.zeros((480, 640), np.uint8)], [None], keypoints=moved)
    expected = -5.0 + likelihood.term.log_likelihood(state[None], moved)[0]
    assert likelihood.log_likelihood(state[None], observation)[0] == pytest.approx(expected)
    bare = Observation(0, [np.zeros((480, 640), np.uint8)], [None])
    assert likelihood.log_likelihood(state[None], bare)[0] == -5.0
    finer = likelihood.at_level(1)
    assert isinstance(finer, WithKeypoints) and finer.level == 1 and finer.skeleton is skeleton
    assert likelihood.kind == "constant+keypoints"


def test_the_kernel_equals_the_plain_version_on_a_distorted_rig():
    from pfmocap.geometry.rigs import named_rig

    skeleton = standard()
    rig = named_rig("humaneva4")
    cameras = CameraRig([Camera(c.name, c.size, c.K, np.array([-0.2, 0.05, 0.001, -0.002, 0.01]),
                                c.R, c.t) for c in rig])
    rng = np.random.default_rng(3)
    states = np.zeros((40, skeleton.layout.size))
    states[:, 2] = 1.0
    states[:, 3:] = rng.normal(0.0, 0.3, (40, skeleton.layout.size - 3))
    states[:, :2] = rng.normal(0.0, 0.5, (40, 2))
    truth = skeleton.joint_positions(states[:1])[0]
    keypoints = empty_points(1, len(cameras))[0]
    names = skeleton.joint_names
    for c, camera in enumerate(cameras):
        for joint, landmark in JOINT_LANDMARKS.items():
            keypoints[c, landmark, :2] = camera.project(truth[names.index(joint)]) \
                + rng.normal(0.0, 8.0, 2)
            keypoints[c, landmark, 2] = rng.uniform(0.3, 1.0)
    for settings in (KeypointSettings(), KeypointSettings(landmark_offsets=False)):
        term = KeypointTerm(skeleton, cameras, settings)
        np.testing.assert_allclose(term.log_likelihood(states, keypoints),
                                   term.log_likelihood_reference(states, keypoints), rtol=1e-6)


def test_with_keypoints_on_the_silhouette_likelihood_is_the_sum(synthetic_session):
    from pfmocap.body import load_body_model
    from pfmocap.likelihood import tracking_likelihood
    from pfmocap.vision.observation import observe

    session = synthetic_session(frames=slice(0, 12), fps=30, noise="clean")
    model = load_body_model("pca")
    shape = session.truth["shape"][:model.n_shape]
    likelihood = tracking_likelihood(model, shape, session.cameras)
    observation = observe(session, 0)
    observation.keypoints = empty_points(1, len(session.cameras))[0]
    observation.keypoints[:, list(JOINT_LANDMARKS.values()), :2] = 300.0
    observation.keypoints[:, list(JOINT_LANDMARKS.values()), 2] = 0.9
    states = session.truth["states"][:3]
    expected = (likelihood.image.log_likelihood(states, observation)
                + likelihood.term.log_likelihood(states, observation.keypoints))
    np.testing.assert_allclose(likelihood.log_likelihood(states, observation), expected)


def test_the_likelihood_entry_point_makes_each_kind():
    """pfmocap.likelihood.Likelihood: the silhouette+edge likelihood (with the keypoints'
    term, or without), bodytrack's on its primitive model, and a clear error otherwise;
    each offers the pose-likelihood interface."""
    from pfmocap.body import load_body_model
    from pfmocap.geometry.rigs import ring_rig
    from pfmocap.likelihood import Likelihood, SilhouetteEdgeLikelihood, WithKeypoints

    cameras = ring_rig(4)
    pca = load_body_model("pca")
    with_keypoints = Likelihood(pca, pca.default_shape(), cameras, level=3)
    assert isinstance(with_keypoints, WithKeypoints)
    assert with_keypoints.kind == "silhouette+edge+keypoints" and with_keypoints.level == 3
    assert with_keypoints.at_level(1).level == 1
    plain = Likelihood(pca, pca.default_shape(), cameras, keypoints=False)
    assert isinstance(plain, SilhouetteEdgeLikelihood) and plain.level == 2
    with pytest.raises(InputError, match="bodytrack primitive model"):
        Likelihood(pca, pca.default_shape(), cameras, "bodytrack")
    with pytest.raises(InputError, match="unknown likelihood 'nope'"):
        Likelihood(pca, pca.default_shape(), cameras, "nope")


def test_the_compiled_landmarks_are_landmark_positions():
    from pfmocap.likelihood.keypoints import _landmark_points
    from pfmocap.vision.keypoints import landmark_layout

    skeleton = standard()
    names = list(landmark_sites(True))
    names = [n for n in names if landmark_sites(True)[n][0] in skeleton.joint_names]
    layout = landmark_layout(skeleton, names)
    rng = np.random.default_rng(2)
    layout_of = skeleton.layout
    states = np.clip(rng.normal(0.0, 0.5, (50, layout_of.size)), layout_of.lower,
                     layout_of.upper)
    transforms, joints = skeleton.forward_kinematics(states)
    np.testing.assert_allclose(_landmark_points(transforms, *layout),
                               landmark_positions(skeleton, transforms, joints, names),
                               rtol=0, atol=1e-12)
    assert np.abs(layout[2]).max() > 0.01  # some landmarks do sit off their joints
