"""The .blend export, opened by Blender itself: the scene at the capture rate, the subject's
surface posed as pfmocap poses it frame by frame, the cameras projecting as ours do."""

import json
import os
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pfmocap import cli
from pfmocap.body import load_body_model
from pfmocap.io.blend import BLENDER_PYTHON
from pfmocap.io.results import write_result
from pfmocap.tracking.tracker import TrackResult

BLENDER = os.environ.get(BLENDER_PYTHON)
pytestmark = pytest.mark.skipif(
    not BLENDER, reason=f"no Blender Python: ${BLENDER_PYTHON} unset (`make install-blender` "
                        "makes .venv-blender with bpy, which needs numpy < 2, and make test "
                        "then uses it)")


def probe_output(done) -> dict:
    lines = [x for x in done.stdout.splitlines() if x.startswith("PROBE")]
    assert lines, done.stderr[-2000:]
    return json.loads(lines[0][len("PROBE"):])


def test_the_blend_plays_the_motion_at_the_capture_rate_through_the_cameras(
        synthetic_session, tmp_path):
    session = synthetic_session(frames=slice(0, 24), fps=30, noise="clean", seed=6)
    truth = session.truth
    model = load_body_model("pca")
    states = truth["states"]
    T = len(states)
    skeleton = model.skeleton_for(truth["shape"])
    result = TrackResult(frames=np.arange(T), states=states, best=states,
                         joints=skeleton.joint_positions(states), log_likelihood=np.zeros(T),
                         ess=np.ones(T), spread_mm=np.zeros((T, skeleton.n_joints)))
    path = write_result(tmp_path / "result", result, truth["shape"], skeleton.joint_names,
                        "pca", {"fps": session.fps})
    scene = tmp_path / "scene.blend"
    assert cli.main(["export", str(path), "--format", "blend", "--session",
                     str(session.path), "--out", str(scene)]) == 0
    points = truth["positions"][0, :6]
    (tmp_path / "points.json").write_text(json.dumps({"points": points.tolist(),
                                                      "frames": [0, T // 2, T - 1]}))
    done = subprocess.run([BLENDER, str(Path(__file__).with_name("blend_probe.py")),
                           str(scene), str(tmp_path / "points.json")],
                          capture_output=True, text=True, timeout=300)
    found = probe_output(done)
    assert found["fps"] == pytest.approx(session.fps)
    assert (found["frame_start"], found["frame_end"]) == (0, T - 1)
    assert found["types"].count("CAMERA") == len(session.cameras)
    assert found["bones"] == skeleton.n_joints
    for frame in (0, T // 2, T - 1):  # Blender's frame k is the motion's frame k
        theirs = np.array(found["vertices"][str(frame)])
        ours = model.vertices(truth["shape"], states[frame:frame + 1])[0]
        error = np.linalg.norm(theirs - ours, axis=1)
        assert error.mean() < 0.003 and np.percentile(error, 99) < 0.02, (frame, error.mean())
    for camera in session.cameras:
        seen = found["cameras"][camera.name]
        pinhole = replace(camera, distortion=np.zeros(5))  # Blender models no distortion
        np.testing.assert_allclose(seen["pixels"], pinhole.project(points), atol=1.0)
        assert seen["backgrounds"] == 1 and seen["source"] == ["SEQUENCE"]


def test_blenders_bvh_importer_plays_our_bvh_at_its_rate(tmp_path):
    """With "Update Scene FPS" (as the README says) the scene takes the capture's rate."""
    from pfmocap.body.skeletons import standard
    from pfmocap.io.bvh import write_bvh
    from pfmocap.io.exports import bvh_clip

    skeleton = standard()
    states = np.zeros((40, skeleton.layout.size))
    states[:, 1] = np.linspace(0, 1, 40)  # walking 1 m along y
    path = write_bvh(bvh_clip(skeleton, states, 50.0), tmp_path / "motion.bvh")
    (tmp_path / "points.json").write_text(json.dumps({"points": [], "frames": []}))
    done = subprocess.run([BLENDER, str(Path(__file__).with_name("blend_probe.py")),
                           str(path), str(tmp_path / "points.json")],
                          capture_output=True, text=True, timeout=300)
    found = probe_output(done)
    assert found["fps"] == pytest.approx(50.0)
    (first, last), = found["actions"]
    assert last - first + 1 == 40  # (the importer never shortens the scene's 250 frames)
    assert found["bones"] == skeleton.n_joints


def test_blenders_gltf_importer_gives_a_smooth_skin_playing_the_motion(tmp_path):
    """File › Import › glTF 2.0 on our GLB: one smooth-shaded mesh with its material, the
    skeleton, and at every frame probed the surface pfmocap poses."""
    from pfmocap.io.gltf import write_glb

    model = load_body_model("pca")
    beta = model.default_shape()
    layout = model.skeleton.layout
    states = np.zeros((12, layout.size))
    states[:, 1] = np.linspace(0.0, 0.5, 12)
    states[:, layout.index("l_elbow.flex")] = np.linspace(0.0, 1.2, 12)
    path = write_glb(tmp_path / "motion.glb", model, beta, states, fps=30.0)
    (tmp_path / "points.json").write_text(json.dumps({"points": [], "frames": [0, 11]}))
    done = subprocess.run([BLENDER, str(Path(__file__).with_name("blend_probe.py")),
                           str(path), str(tmp_path / "points.json")],
                          capture_output=True, text=True, timeout=300)
    found = probe_output(done)
    assert "MESH" in found["types"] and found["smooth"] is True
    assert "skin" in found["materials"] and found["bones"] == model.skeleton.n_joints
    for frame in (0, 11):
        theirs = np.array(found["vertices"][str(frame)])
        ours = model.vertices(beta, states[frame:frame + 1])[0]
        error = np.linalg.norm(theirs - ours, axis=1)
        assert error.mean() < 0.003 and np.percentile(error, 99) < 0.02, (frame, error.mean())
