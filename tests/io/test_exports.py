"""Exports re-read by our own and by independent readers (bvhio, c3d)."""

import json

import numpy as np
import pytest

from pfmocap import cli
from pfmocap.body import load_body_model
from pfmocap.body.markers import virtual_markers
from pfmocap.io.bvh import read_bvh
from pfmocap.io.results import read_result, write_result
from pfmocap.tracking.tracker import TrackResult

FPS = 50.0


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    model = load_body_model("pca")
    beta = model.shape_prior.sample(np.random.default_rng(0), 1)[0]
    skeleton = model.skeleton_for(beta)
    layout = skeleton.layout
    states = layout.clip(np.random.default_rng(1).normal(0, 0.3, (6, layout.size)))
    states[:, :3] = [0.3, -0.2, 0.05]
    T, J = len(states), skeleton.n_joints
    result = TrackResult(frames=np.arange(T), states=states, best=states,
                         joints=skeleton.joint_positions(states), log_likelihood=np.zeros(T),
                         ess=np.ones(T), spread_mm=np.zeros((T, J)))
    path = tmp_path_factory.mktemp("exports") / "result"
    write_result(path, result, beta, skeleton.joint_names, "pca", {"fps": FPS})
    return read_result(path), skeleton


def export(saved, fmt, tmp_path):
    out = tmp_path / f"motion.{fmt}"
    assert cli.main(["export", str(saved[0].path), "--format", fmt, "--out", str(out)]) == 0
    return out


def test_bvh_round_trip_in_our_reader_and_in_bvhio(saved, tmp_path):
    result, skeleton = saved
    path = export(saved, "bvh", tmp_path)
    clip = read_bvh(path)
    assert clip.scale == pytest.approx(1.0) or clip.scale > 0
    np.testing.assert_allclose(read_bvh(path, scale=1.0).positions(), result.joints, atol=1e-5)
    bvhio = pytest.importorskip("bvhio")
    root = bvhio.readAsHierarchy(str(path))
    names = skeleton.joint_names
    for frame in (0, 3):
        root.loadPose(frame)
        found = {joint.Name: np.array(joint.PositionWorld) for joint, _, _ in root.layout()}
        y_up = np.array([found[n] for n in names])
        ours = y_up @ np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # back to z up
        assert np.abs(ours - result.joints[frame]).max() < 0.001


def test_c3d_is_read_back_by_the_c3d_library(saved, tmp_path):
    import c3d

    result, _ = saved
    path = export(saved, "c3d", tmp_path)
    with open(path, "rb") as stream:
        reader = c3d.Reader(stream)
        frames = [points[:, :3] for _, points, _ in reader.read_frames()]
        rate = reader.point_rate
    assert rate == pytest.approx(FPS) and len(frames) == len(result.joints)
    np.testing.assert_allclose(np.array(frames) / 1000.0, result.joints, atol=1e-5)


def read_trc(path):
    lines = path.read_text().splitlines()
    units = lines[2].split("\t")[4]
    names = [n for n in lines[3].split("\t")[2:] if n]
    frames = np.array([line.split("\t")[2:] for line in lines[6:]], dtype=float)
    y_up = frames.reshape(len(frames), -1, 3)
    return units, names, y_up[..., [0, 2, 1]] * np.array([1.0, -1.0, 1.0])  # back to z up


def test_trc_is_metres_with_pose2sims_names_and_a_crown(saved, tmp_path):
    result, skeleton = saved
    units, names, z_up = read_trc(export(saved, "trc", tmp_path))
    assert units == "m" and len(z_up) == len(result.joints)
    for joint, name in (("l_knee", "LKnee"), ("r_wrist", "RWrist"), ("neck", "Neck"),
                        ("l_hip", "LHip")):
        np.testing.assert_allclose(z_up[:, names.index(name)],
                                   result.joints[:, skeleton.joint_index(joint)], atol=1e-6)
    hips = result.joints[:, [skeleton.joint_index("l_hip"), skeleton.joint_index("r_hip")]]
    np.testing.assert_allclose(z_up[:, names.index("Hip")], hips.mean(axis=1), atol=1e-6)
    assert {"Head", "Nose", "LHeel", "RBigToe", "LSmallToe"} <= set(names)
    out = tmp_path / "mm.trc"
    assert cli.main(["export", str(result.path), "--format", "trc", "--units", "mm",
                     "--out", str(out)]) == 0
    units_mm, _, in_mm = read_trc(out)
    assert units_mm == "mm"
    np.testing.assert_allclose(in_mm / 1000.0, z_up, atol=1e-6)


def test_the_crown_is_the_top_of_the_head_and_the_toes_are_in_front():
    model = load_body_model("pca")
    beta = model.default_shape()
    rest = np.zeros((1, model.skeleton.layout.size))
    markers = virtual_markers(model, beta, rest)
    vertices = model.rest_vertices(beta)
    assert markers["Head"][0, 2] == pytest.approx(vertices[:, 2].max(), abs=0.005)
    assert markers["LBigToe"][0, 1] < markers["LAnkle"][0, 1] - 0.08  # forward is −y
    assert markers["LHeel"][0, 1] > markers["LAnkle"][0, 1]
    assert markers["LBigToe"][0, 0] < markers["LSmallToe"][0, 0]  # the big toe medial
    assert markers["RBigToe"][0, 0] > markers["RSmallToe"][0, 0]
    assert markers["Nose"][0, 1] < markers["Head"][0, 1] - 0.05


def test_json_npz(saved, tmp_path):
    result, _ = saved
    data = json.loads(export(saved, "json", tmp_path).read_text())
    np.testing.assert_allclose(data["states"], result.arrays["states"])
    with np.load(export(saved, "npz", tmp_path)) as npz:
        np.testing.assert_allclose(npz["joints"], result.joints)
    assert export(saved, "glb", tmp_path).stat().st_size > 100_000  # checked in test_gltf
