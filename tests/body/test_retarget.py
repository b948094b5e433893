"""Retargeting the shared CMU and Bandai clips onto the standard skeleton."""

import numpy as np
import pytest

from pfmocap.body.retarget import JOINT_MAPS, choose_joint_map, retarget_clip
from pfmocap.body.skeletons import standard
from pfmocap.errors import InputError
from pfmocap.io.bvh import read_bvh

from ..conftest import SHARED_DATA

CLIPS = sorted(p.name for p in (SHARED_DATA / "mocap").glob("*.bvh"))
FRAMES = slice(0, 90)


@pytest.fixture(scope="module", params=CLIPS)
def retargeted(request, shared_data):
    clip = read_bvh(shared_data / "mocap" / request.param)
    return clip, retarget_clip(clip, standard("expmap"), frames=FRAMES)


def test_every_clip_fits_within_15_mm(retargeted):
    clip, result = retargeted
    assert result.states.shape == (90, 43)
    assert result.mean_residual_mm < 15.0, result.per_joint_mm
    # the reported residuals are the real distances to the targets: the captured joints,
    # only the toes turned about the ankles
    names = result.skeleton.joint_names
    columns = [clip.joint_index(result.joint_map[n]) for n in names]
    captured = clip.positions(FRAMES)[:, columns]
    fitted = result.skeleton.joint_positions(result.states)
    np.testing.assert_allclose(np.linalg.norm(fitted - result.targets, axis=-1) * 1000,
                               result.residuals_mm, atol=1e-9)
    toes = [names.index("l_toe"), names.index("r_toe")]
    others = np.setdiff1d(np.arange(len(names)), toes)
    np.testing.assert_array_equal(result.targets[:, others], captured[:, others])
    for ankle, toe in (("l_ankle", "l_toe"), ("r_ankle", "r_toe")):
        a, t = names.index(ankle), names.index(toe)
        np.testing.assert_allclose(np.linalg.norm(result.targets[:, t] - result.targets[:, a],
                                                  axis=-1),
                                   np.linalg.norm(captured[:, t] - captured[:, a], axis=-1))


def _elevation_deg(vectors):
    return np.degrees(np.arctan2(vectors[..., 2], np.linalg.norm(vectors[..., :2], axis=-1)))


@pytest.mark.parametrize("name", ["dataset-1_bow_normal_001.bvh", "131_03.bvh"])
def test_planted_feet_take_the_skeletons_rest_elevation(shared_data, bandai_clip, name):
    # Bandai's toe joints sit 40° below their ankles on a planted foot, ours 19.5°:
    # fitted point for point, the subject would stand on tiptoe
    clip = read_bvh(bandai_clip(name) if name.startswith("dataset")
                    else shared_data / "mocap" / name)
    skeleton = standard("expmap")
    result = retarget_clip(clip, skeleton, frames=slice(0, 300, 10))
    names = result.skeleton.joint_names
    rest = result.skeleton.joint_positions(result.skeleton.rest_state()[None])[0]
    fitted = result.skeleton.joint_positions(result.states)
    for side in "lr":
        a, t = names.index(f"{side}_ankle"), names.index(f"{side}_toe")
        ours = _elevation_deg(rest[t] - rest[a])
        height = fitted[:, a, 2]
        planted = height <= np.quantile(height, 0.2) + 0.01
        found = np.median(_elevation_deg(fitted[planted, t] - fitted[planted, a]))
        assert found == pytest.approx(ours, abs=2.0), (side, found, ours)
    if name.startswith("dataset"):
        assert min(result.foot_corrections_deg.values()) > 15.0
    unlevelled = retarget_clip(clip, skeleton, frames=slice(0, 300, 10), feet=False)
    assert unlevelled.foot_corrections_deg == {}


def test_states_respect_limits_and_the_expmap_stays_below_pi(retargeted):
    _, result = retargeted
    layout = result.skeleton.layout
    assert (result.states >= layout.lower - 1e-12).all()
    assert (result.states <= layout.upper + 1e-12).all()
    for j, joint in enumerate(result.skeleton.joints):
        if joint.kind == "ball" and joint.parameterisation == "expmap":
            angles = np.linalg.norm(result.states[:, layout.slices[j]], axis=1)
            assert (angles <= np.pi + 1e-9).all()


def test_bone_lengths_follow_the_subject(retargeted):
    clip, result = retargeted
    columns = [clip.joint_index(result.joint_map[n]) for n in ("l_knee", "l_ankle")]
    captured = np.linalg.norm(np.diff(clip.positions(FRAMES)[:, columns], axis=1), axis=-1)
    shank = np.linalg.norm(result.skeleton.offsets[result.skeleton.joint_index("l_ankle")])
    assert shank == pytest.approx(np.median(captured), rel=1e-6)


def test_a_jump_from_the_t_pose_does_not_trap_the_fit(shared_data):
    # CMU frame 0 is an added T-pose; frame 1 has the arms down: a local minimum for a warm start
    clip = read_bvh(shared_data / "mocap" / "01_01.bvh")
    result = retarget_clip(clip, standard("expmap"), frames=slice(0, 5))
    assert result.residuals_mm[1:].max() < 30.0


def test_maps_are_chosen_by_name_and_unknown_skeletons_are_refused(shared_data):
    skeleton = standard()
    assert choose_joint_map(skeleton, read_bvh(shared_data / "mocap" / "131_01.bvh")) \
        == JOINT_MAPS["cmu-131"]
    assert choose_joint_map(skeleton, read_bvh(shared_data / "mocap" / "01_01.bvh")) \
        == JOINT_MAPS["cmu"]
    clip = read_bvh(shared_data / "mocap" / "131_03.bvh")
    clip.joint_names = [f"bone{k}" for k in range(clip.n_joints)]
    with pytest.raises(InputError, match="no built-in joint map.*Hips"):
        retarget_clip(clip, skeleton)
    with pytest.raises(InputError, match="joint_map gives no clip joint for"):
        retarget_clip(clip, skeleton, joint_map={"pelvis": "bone1"})


def test_bandai_clips_take_the_bandai_map(bandai_clip):
    clip = read_bvh(bandai_clip("dataset-1_bow_normal_001.bvh"))
    assert choose_joint_map(standard(), clip) == JOINT_MAPS["bandai"]


def test_a_root_in_euler_angles_retargets_as_well(shared_data):
    from dataclasses import replace

    from pfmocap.body.skeleton import Skeleton

    clip = read_bvh(shared_data / "mocap" / "131_01.bvh")
    standard_skeleton = standard("expmap")
    euler_root = Skeleton([replace(standard_skeleton.joints[0], order="ZXY")]
                          + standard_skeleton.joints[1:])
    result = retarget_clip(clip, euler_root, frames=slice(0, 30))
    assert result.mean_residual_mm < 15.0


def test_frame_selections_that_select_nothing_are_refused(shared_data):
    clip = read_bvh(shared_data / "mocap" / "131_01.bvh")
    with pytest.raises(InputError, match="slice or an index array"):
        retarget_clip(clip, standard(), frames=3)
    with pytest.raises(InputError, match="selects no frame"):
        retarget_clip(clip, standard(), frames=slice(5, 5))
