"""report.html of a session without truth: the mask IoU per camera, the session named."""

import re
import shutil

import cv2
import numpy as np

from pfmocap import cli
from pfmocap.body import load_body_model
from pfmocap.io.results import write_result
from pfmocap.report.plots import ess_varies, plot_diagnostics
from pfmocap.tracking.tracker import TrackResult


def _result(session, folder, settings: dict):
    truth = session.truth
    skeleton = load_body_model("pca").skeleton_for(truth["shape"])
    states = truth["states"].copy()
    states[:, 0] += 0.05
    T, J = len(states), skeleton.n_joints
    result = TrackResult(frames=np.arange(T), states=states, best=states,
                         joints=skeleton.joint_positions(states),
                         log_likelihood=np.zeros(T), ess=np.full(T, 150.0),
                         spread_mm=np.ones((T, J)))
    return write_result(folder, result, truth["shape"], skeleton.joint_names, "pca",
                        {"fps": session.fps, "tracker": {"n_particles": 300}, **settings})


def test_a_session_without_truth_reports_the_mask_iou(synthetic_session, tmp_path):
    session = synthetic_session(frames=slice(0, 24), fps=30, noise="clean", seed=6)
    copy = shutil.copytree(session.path, tmp_path / "street_take_3")
    (copy / "truth.npz").unlink()
    left = session.cameras.names[2]
    path = _result(session, tmp_path / "result", {"left_out_camera": left})
    assert cli.main(["report", str(path), str(copy)]) == 0
    page = (path / "report.html").read_text()
    assert "<title>pfmocap: session street_take_3, result result</title>" in page
    assert "MPJPE" not in page and "Mask agreement" in page
    table = page[page.index("Mask agreement"):]
    for camera in session.cameras.names:
        role = "left out: cross-view" if camera == left else "tracked"
        assert re.search(rf"<td>{camera}</td><td>{role}</td><td>0\.\d\d\d</td>", table)
    assert "<td>all tracked</td>" in table and f"cross-view IoU in {left}, mean" in page
    assert "mask_iou.png" in page and "150 in every frame" in page  # the ESS: not plotted
    shutil.rmtree(copy / "masks")
    assert cli.main(["report", str(path), str(copy)]) == 0
    assert "has no masks/ to check the result against" in (path / "report.html").read_text()


def test_the_ess_is_plotted_only_where_it_varies(tmp_path):
    frames = np.arange(20)
    fixed, varying = np.full(20, 400.0), np.linspace(40.0, 400.0, 20)
    assert not ess_varies(fixed) and ess_varies(varying) and not ess_varies(fixed[:1])
    heights = []
    for ess in (fixed, varying):
        path = plot_diagnostics(tmp_path / f"d{len(heights)}.png", frames, -frames * 1.0, ess,
                                np.ones((20, 3)), 800)
        heights.append(cv2.imread(str(path)).shape[0])
    assert heights[1] > heights[0]  # one more panel


def test_the_report_shows_the_keypoint_checks(synthetic_session, tmp_path):
    from pfmocap.io.session import load_session
    from pfmocap.vision.keypoints import SessionKeypoints
    from tests.vision.exact_keypoints import exact_keypoints

    session = synthetic_session(frames=slice(0, 24), fps=30, noise="clean", seed=6)
    copy = load_session(shutil.copytree(session.path, tmp_path / "session"))
    truth = copy.truth
    points = exact_keypoints(copy.cameras, truth["positions"],
                             [str(n) for n in truth["joint_names"]])
    SessionKeypoints(points, np.arange(len(points)), copy.cameras.names).write(
        copy.path / "keypoints.npz")
    path = _result(session, tmp_path / "result", {})  # the truth moved 5 cm along x
    assert cli.main(["report", str(path), str(copy.path)]) == 0
    page = (path / "report.html").read_text()
    table = page[page.index("Keypoints (no truth needed)"):]
    assert re.search(r"<td>l_wrist</td><td>\d+\.\d</td><td>\d+\.\d</td><td>24</td>"
                     r"<td>50\.0</td><td>50\.0</td><td>\d+\.\d</td><td>\d+\.\d</td>"
                     r"<td>6</td>", table), table[:600]
    assert "3D landmarks median (mm)" in table
    assert "limbs from the triangulated keypoints, median (mm)" in page
