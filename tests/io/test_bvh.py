"""BVH reading on the real clips of ../shared/data/mocap, writing, and malformed files."""

import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pfmocap.errors import InputError, PfmocapError
from pfmocap.io.bvh import RATE_ROUNDING, read_bvh, write_bvh

from ..conftest import DEVELOPMENT_DATA, SHARED_DATA

CLIPS = sorted(p.name for p in (SHARED_DATA / "mocap").glob("*.bvh"))


def header(path):
    text = path.read_text()
    frames = int(re.search(r"Frames:\s*(\d+)", text).group(1))
    frame_time = float(re.search(r"Frame Time:\s*([0-9.]+)", text).group(1))
    return frames, frame_time, len(re.findall(r"^\s*(?:ROOT|JOINT)\s", text, flags=re.M))


@pytest.fixture(scope="module", params=CLIPS)
def clip_and_path(request, shared_data):
    path = shared_data / "mocap" / request.param
    return read_bvh(path), path


def test_shared_clips_are_there(shared_data):
    # the three CMU clips everywhere; Bandai's four only in the developers' data
    assert {"01_01.bvh", "131_01.bvh", "131_03.bvh"} <= set(CLIPS)
    assert len(CLIPS) == (7 if SHARED_DATA == DEVELOPMENT_DATA else 3)


def test_every_clip_loads_with_its_header_counts_and_rate(clip_and_path):
    clip, path = clip_and_path
    frames, frame_time, joints = header(path)
    assert clip.n_frames == frames and clip.n_joints == joints
    assert clip.fps == pytest.approx(1.0 / frame_time, rel=RATE_ROUNDING)  # whole if near
    assert np.isfinite(clip.positions()).all()


def test_units_are_inferred_and_people_are_human_sized(clip_and_path):
    clip, path = clip_and_path
    expected = 0.056444 if path.name[0].isdigit() else 0.01  # CMU units, Bandai centimetres
    assert clip.scale == expected
    # joints and end sites span 1.3–1.6 m: the head end sites sit below the crown
    assert 1.3 < clip.height(1) < 1.9
    positions = clip.positions()
    assert np.percentile(positions[..., 2], 1) > -0.1  # z is up: nothing far below the floor


def reference_positions(clip, frame):
    """Forward kinematics written out joint by joint with scipy, for one frame."""
    values = clip.motion[frame]
    column = 0
    world_R, world_t = [], []
    for j, parent in enumerate(clip.parents):
        t = clip.offsets[j].copy()
        order, angles = "", []
        for name in clip.channels[j]:
            if name.endswith("position"):
                t["XYZ".index(name[0])] = values[column]
            else:
                order += name[0]
                angles.append(values[column])
            column += 1
        R = Rotation.from_euler(order, angles, degrees=True).as_matrix() if order else np.eye(3)
        if parent < 0:
            world_R.append(R)
            world_t.append(t)
        else:
            world_R.append(world_R[parent] @ R)
            world_t.append(world_R[parent] @ t + world_t[parent])
    y_up = np.array(world_t) * clip.scale
    return np.stack([y_up[:, 0], -y_up[:, 2], y_up[:, 1]], axis=1)  # y up → z up


def test_positions_agree_with_a_hand_written_forward_kinematics(clip_and_path):
    clip, _ = clip_and_path
    frames = [0, clip.n_frames // 2, clip.n_frames - 1]
    ours = clip.positions(np.array(frames))
    for k, frame in enumerate(frames):
        np.testing.assert_allclose(ours[k], reference_positions(clip, frame), atol=1e-9)


def test_parsed_values_are_the_files_numbers(shared_data):
    clip = read_bvh(shared_data / "mocap" / "131_01.bvh")
    np.testing.assert_allclose(clip.offsets[clip.joint_index("LeftHip")],
                               [1.24777, -1.64261, 0.71711])
    np.testing.assert_allclose(clip.motion[0, :3], [5.2300, 16.9002, -33.8986])
    assert clip.channels[0] == ["Xposition", "Yposition", "Zposition",
                                "Zrotation", "Yrotation", "Xrotation"]


def test_bandai_position_channels_replace_the_offsets(bandai_clip):
    clip = read_bvh(bandai_clip("dataset-1_walk_normal_001.bvh"))
    assert not clip.starts_with_added_rest_pose()
    assert all(len(c) == 6 for c in clip.channels)
    assert clip.height(0) < 1.9  # adding channel and offset would give 2.8 m people
    root = clip.positions()[:, clip.joint_index("joint_Root")]
    np.testing.assert_allclose(root, 0.0, atol=1e-9)
    hips = clip.positions()[:, clip.joint_index("Hips")]
    assert np.ptp(hips[:, :2], axis=0).max() > 0.5  # the walk moves the hips, not the root


def test_read_write_read_reproduces_positions(clip_and_path, tmp_path):
    clip, _ = clip_and_path
    out = write_bvh(clip, tmp_path / "copy.bvh")
    again = read_bvh(out)
    assert again.joint_names == clip.joint_names and again.scale == clip.scale
    assert again.fps == pytest.approx(clip.fps, rel=1e-6)
    np.testing.assert_allclose(again.positions(include_end_sites=True),
                               clip.positions(include_end_sites=True), atol=1e-6)
    assert not list(tmp_path.glob("*.tmp"))


def test_explicit_scale_wins(shared_data):
    clip = read_bvh(shared_data / "mocap" / "131_01.bvh", scale=1.0)
    assert clip.scale == 1.0 and clip.height(1) > 20


GOOD = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT knee
  {
    OFFSET 0 -40 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
0 90 0 0 0 0 10 20 30
1 90 0 0 0 0 10 20 30
"""


def test_a_rounded_frame_time_is_the_whole_rate(tmp_path):
    path = tmp_path / "leg.bvh"
    path.write_text(GOOD.replace("Frame Time: 0.04", "Frame Time: 0.0083333"))
    assert read_bvh(path).fps == 120.0
    path.write_text(GOOD.replace("Frame Time: 0.04", "Frame Time: 0.0333667"))  # NTSC
    assert read_bvh(path).fps == pytest.approx(29.97, abs=1e-3)


def test_a_small_file_in_centimetres(tmp_path):
    path = tmp_path / "leg.bvh"
    path.write_text(GOOD.replace("-40", "-80"))
    clip = read_bvh(path)
    assert clip.scale == 0.01 and clip.fps == pytest.approx(25.0)
    np.testing.assert_allclose(clip.positions()[0, 0], [0.0, 0.0, 0.9])  # y up → z up


@pytest.mark.parametrize("broken, message", [
    (GOOD.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"), r"line 9: unknown channel"),
    (GOOD.replace("OFFSET 0 -40 0\n    CHANNELS", "OFFSET 0 -40 zero\n    CHANNELS"),
     r"line 8: expected a number"),
    (GOOD.replace("1 90 0 0 0 0 10 20 30", "1 90 0 0 0 0 10 20"), r"line 20: frame 1 has 8"),
    (GOOD.replace("1 90 0 0 0 0 10 20 30", "1 90 0 0 0 0 10 20 x"), r"line 20: frame 1 has a"),
    (GOOD.replace("Frames: 2", "Frames: 5"), r"header says 5 frames but the file has 2"),
    (GOOD.replace("Frame Time: 0.04", "Frame Time: 0"), r"line 18: expected 'Frame Time"),
    (GOOD.split("MOTION")[0], r"no MOTION section"),
    (GOOD.replace("    End Site", "    End Sight"), r"line 10: expected 'Site'"),
    (GOOD.replace("  }\n}\nMOTION", "  }\nMOTION"), r"ends where"),
    (GOOD.replace("CHANNELS 3 Zrotation", "CHANNELS inf Zrotation"), r"line 9: expected a fin"),
    (GOOD.replace("CHANNELS 3 Zrotation", "CHANNELS nan Zrotation"), r"line 9: expected a fin"),
    (GOOD.replace("OFFSET 0 -40 0\n    CHANNELS", "OFFSET 0 nan 0\n    CHANNELS"),
     r"line 8: expected a finite number"),
    (GOOD.replace("Frame Time: 0.04", "Frame Time: inf"), r"line 18: expected 'Frame Time"),
    (GOOD.replace("1 90 0 0 0 0 10 20 30", "1 90 0 0 0 0 10 inf 30"),
     r"line 20: frame 1 has a value that is not finite"),
    (GOOD.replace("0 90 0 0 0 0 10 20 30", "nan 90 0 0 0 0 10 20 30"),
     r"line 19: frame 0 has a value that is not finite"),
])
def test_malformed_files_name_the_file_and_line(tmp_path, broken, message):
    path = tmp_path / "broken.bvh"
    path.write_text(broken)
    with pytest.raises(PfmocapError, match=re.escape(str(path)) + ".*" + message):
        read_bvh(path)


def test_joints_nested_thousands_deep_are_refused(tmp_path):
    depth = 3000
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 3 Xposition Yposition "
             "Zposition"]
    for k in range(1, depth):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "CHANNELS 1 Zrotation"]
    lines += ["}"] * depth + ["MOTION", "Frames: 0", "Frame Time: 0.04"]
    path = tmp_path / "deep.bvh"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(PfmocapError, match="nested more than 200 deep"):
        read_bvh(path, scale=1.0)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="cannot read BVH file"):
        read_bvh(tmp_path / "nope.bvh")


def test_tolerant_layouts_of_the_motion_header(tmp_path):
    text = "\ufeff" + GOOD.replace("MOTION\n", "MOTION\n\n").replace("Frame Time:", "Frame  Time:")
    text = text.replace("ROOT hips", "ROOT MOTIONhips")
    path = tmp_path / "tolerant.bvh"
    path.write_text(text, encoding="utf-8")
    clip = read_bvh(path)
    assert clip.n_frames == 2 and clip.joint_names[0] == "MOTIONhips"
    assert clip.fps == pytest.approx(25.0)


def test_a_crouching_first_frame_does_not_change_the_unit(tmp_path):
    rows = ["0 90 0 0 0 0 90 0 0"] + ["0 160 0 0 0 0 0 0 0"] * 9  # frame 0: leg lifted
    text = GOOD.replace("-40", "-80").split("MOTION")[0] + "MOTION\nFrames: 10\nFrame Time: 0.04\n"
    path = tmp_path / "crouch.bvh"
    path.write_text(text + "\n".join(rows) + "\n")
    assert read_bvh(path).scale == 0.01


def test_unreadable_headers_and_arguments(tmp_path):
    empty = tmp_path / "empty.bvh"
    empty.write_text(GOOD.replace("Frames: 2", "Frames: 0"))
    with pytest.raises(InputError, match="without frames"):
        read_bvh(empty)
    assert read_bvh(empty, scale=0.01).n_frames == 0
    bad_time = tmp_path / "time.bvh"
    bad_time.write_text(GOOD.replace("Frame Time: 0.04", "Frame Time: 0.03.3"))
    with pytest.raises(PfmocapError, match="line 18: expected 'Frame Time"):
        read_bvh(bad_time)
    with pytest.raises(InputError, match="up_axis"):
        read_bvh(bad_time, up_axis="Y")


def test_write_refuses_joints_out_of_hierarchy_order(tmp_path):
    path = tmp_path / "leg.bvh"
    path.write_text(GOOD)
    clip = read_bvh(path)
    clip.parents = np.array([-1, 0])
    clip.joint_names = ["hips", "knee"]
    write_bvh(clip, tmp_path / "ok.bvh")
    from pfmocap.io.bvh import BvhClip

    shuffled = BvhClip(["r", "a", "b", "a1"], np.array([-1, 0, 0, 1]), np.zeros((4, 3)),
                       [[], [], ["Zrotation"], []], np.zeros((1, 1)), 0.04, 1.0)
    with pytest.raises(InputError, match="depth-first"):
        write_bvh(shuffled, tmp_path / "bad.bvh")


def test_the_added_rest_pose_of_cmu_files_is_recognised(shared_data):
    from pfmocap.io.bvh import read_bvh

    assert read_bvh(shared_data / "mocap" / "01_01.bvh").starts_with_added_rest_pose()
    assert not read_bvh(shared_data / "mocap" / "131_01.bvh").starts_with_added_rest_pose()
