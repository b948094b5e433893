"""Exports re-read by our own and by independent readers (bvhio, c3d)."""

import json

import numpy as np
import pytest

from pfmocap import cli
from pfmocap.body import load_body_model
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


def test_trc_mot_json_npz(saved, tmp_path):
    result, skeleton = saved
    lines = export(saved, "trc", tmp_path).read_text().splitlines()
    assert lines[0].startswith("PathFileType\t4") and lines[2].split("\t")[2] == "6"
    first = np.array(lines[6].split("\t")[2:], dtype=float).reshape(-1, 3)  # a blank line first
    z_up = first[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0]) / 1000.0
    np.testing.assert_allclose(z_up, result.joints[0], atol=1e-6)
    mot = export(saved, "mot", tmp_path).read_text().splitlines()
    assert "inDegrees=yes" in mot and mot[6].startswith("time\tpelvis_tx")
    data = json.loads(export(saved, "json", tmp_path).read_text())
    np.testing.assert_allclose(data["states"], result.arrays["states"])
    with np.load(export(saved, "npz", tmp_path)) as npz:
        np.testing.assert_allclose(npz["joints"], result.joints)
    assert export(saved, "glb", tmp_path).stat().st_size > 100_000  # checked in test_gltf
