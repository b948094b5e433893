"""Checks without ground truth: the tracked silhouette against the masks, leaving a camera
out, and the eval command on sessions with and without truth."""

import json
import shutil

import cv2
import numpy as np
import pytest

from pfmocap import checks, cli
from pfmocap.body import load_body_model
from pfmocap.errors import InputError
from pfmocap.io.results import read_result, write_result
from pfmocap.io.session import load_session
from pfmocap.io.subject import write_subject
from pfmocap.tracking.init import InitialisationResult
from pfmocap.tracking.tracker import TrackResult
from pfmocap.vision.keypoints import landmark_offsets
from pfmocap.vision.raster import rasterise
from tests.vision.exact_keypoints import exact_keypoints


@pytest.fixture(scope="module")
def session(synthetic_session):
    """Six frames of a clean synthetic session: masks are the true body's silhouettes."""
    return synthetic_session(frames=slice(0, 24), fps=30, noise="clean", seed=6)


@pytest.fixture(scope="module")
def model():
    return load_body_model("pca")


def _result(session, model, folder, shift_m: float = 0.0, settings: dict | None = None):
    """A result folder whose states are the truth's, moved ``shift_m`` along x."""
    truth = session.truth
    skeleton = model.skeleton_for(truth["shape"])
    states = truth["states"].copy()
    states[:, 0] += shift_m
    T, J = len(states), skeleton.n_joints
    result = TrackResult(frames=np.arange(T), states=states, best=states,
                         joints=skeleton.joint_positions(states), log_likelihood=np.zeros(T),
                         ess=np.full(T, 50.0), spread_mm=np.ones((T, J)))
    return write_result(folder, result, truth["shape"], skeleton.joint_names, "pca",
                        {"fps": session.fps, **(settings or {})})


def _copy_without_truth(session, folder):
    copy = shutil.copytree(session.path, folder)
    (copy / "truth.npz").unlink()
    return copy


def test_the_true_poses_fit_the_masks_and_a_20_cm_shift_does_not(session, model):
    truth, frames = session.truth, np.arange(session.n_frames)
    exact = checks.mask_agreement(session, model, truth["shape"], truth["states"], frames)
    shifted_states = truth["states"].copy()
    shifted_states[:, 0] += 0.2
    shifted = checks.mask_agreement(session, model, truth["shape"], shifted_states, frames)
    assert exact.iou.shape == (session.n_frames, 4) and exact.cameras == session.cameras.names
    for camera in exact.cameras:
        assert exact.camera_summary(camera)["min"] > 0.95
        assert shifted.camera_summary(camera)["mean"] < 0.45
    assert exact.overall()["frames_below"] == 0
    assert shifted.overall() == {**shifted.overall(), "frames": 24, "frames_below": 24}
    assert exact.notes() == [] and shifted.notes() == []


class _OneCameraSession:
    """A session of one camera whose mask is given."""

    def __init__(self, real, mask):
        self.path, self.has_masks = real.path, True
        self.cameras = type(real.cameras)([real.cameras[0]])
        self._mask = mask

    def mask(self, t, camera):
        return self._mask


def test_the_iou_is_the_overlap_over_the_union(session, model):
    truth = session.truth
    camera = session.cameras[0]
    vertices = model.vertices(truth["shape"], truth["states"][:1])[0]
    silhouette = rasterise(camera.project(vertices), model.faces, camera.size)
    columns = np.flatnonzero(silhouette.any(axis=0))
    mask = silhouette.copy()
    mask[:, :columns[len(columns) // 2]] = False  # the body's left half not in the mask
    mask[:10, :20] = True  # and 200 pixels of something else, far from the body
    assert not silhouette[:10, :20].any()
    kept, body = np.count_nonzero(mask) - 200, np.count_nonzero(silhouette)
    found = checks.mask_agreement(_OneCameraSession(session, mask), model, truth["shape"],
                                  truth["states"][:1], [0])
    assert found.iou[0, 0] == pytest.approx(kept / (body + 200))
    assert 0.3 < found.iou[0, 0] < 0.7


def test_empty_and_missing_masks_are_named_not_measured(session, model):
    truth = session.truth
    empty = np.zeros((camera_height(session), session.cameras[0].size[0]), dtype=bool)
    blank = _OneCameraSession(session, empty)
    found = checks.mask_agreement(blank, model, truth["shape"], truth["states"][:3], [0, 1, 2])
    name = session.cameras[0].name
    assert np.isnan(found.iou).all() and found.empty == {name: [0, 1, 2]}
    assert found.camera_summary(name) == {"frames": 0, "mean": None, "median": None,
                                          "min": None, "frames_below": 0}
    assert found.notes() == [f"{name}: mask empty in 3 of 3 frames (0, 1, 2): no IoU there"]
    table = "\n".join(checks.iou_table(checks.iou_figures(found)))
    assert "no frame with a mask to compare with" in table and "mask empty in 3" in table
    missing = checks.mask_agreement(_OneCameraSession(session, None), model, truth["shape"],
                                    truth["states"][:1], [0])
    assert missing.missing == {name: [0]} and "mask missing" in missing.notes()[0]
    wrong_size = _OneCameraSession(session, np.ones((10, 10), dtype=bool))
    with pytest.raises(InputError, match=f"mask of camera '{name}' at frame 0 is 10×10"):
        checks.mask_agreement(wrong_size, model, truth["shape"], truth["states"][:1], [0])


def camera_height(session) -> int:
    return session.cameras[0].size[1]


def test_eval_without_truth_prints_the_iou_table(session, model, tmp_path, capsys):
    copy = _copy_without_truth(session, tmp_path / "session")
    result = _result(session, model, tmp_path / "result", shift_m=0.2)
    assert cli.main(["eval", str(result), str(copy)]) == 0
    out = capsys.readouterr().out
    assert "MPJPE" not in out and "frames < 0.5" in out
    for camera in session.cameras.names:
        assert "6 of 6" in next(line for line in out.splitlines()
                                 if line.strip().startswith(camera))
    assert "has no 2D keypoints" in out
    assert cli.main(["eval", str(result), str(copy), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    figures = report["mask_iou"]
    assert report["frames"] == 6 and set(figures["per_camera"]) == set(session.cameras.names)
    assert figures["overall"]["frames"] == 24 and figures["overall"]["mean"] < 0.45
    assert figures["cross_view"] is None and report["keypoints"] is None


def test_eval_with_truth_prints_both(session, model, tmp_path, capsys):
    result = _result(session, model, tmp_path / "result")
    assert cli.main(["eval", str(result), str(session.path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)
    assert report["mask_iou"]["overall"]["min"] > 0.95


def test_eval_names_an_empty_mask_and_a_session_with_nothing_to_check(session, model,
                                                                      tmp_path, capsys):
    copy = _copy_without_truth(session, tmp_path / "session")
    name = session.cameras.names[1]
    path = next(iter(sorted((copy / "masks" / name).glob("*.png"))))
    cv2.imwrite(str(path), np.zeros_like(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)))
    result = _result(session, model, tmp_path / "result")
    assert cli.main(["eval", str(result), str(copy)]) == 0
    assert f"note: {name}: mask empty in 1 of 6 frames (0)" in capsys.readouterr().out
    shutil.rmtree(copy / "masks")
    assert cli.main(["eval", str(result), str(copy)]) == 1
    assert "neither truth.npz nor masks/" in capsys.readouterr().err


def test_a_camera_left_out_is_recorded_and_checked_as_the_cross_view(session, model,
                                                                     tmp_path, capsys):
    truth = session.truth
    subject = write_subject(InitialisationResult("pca", truth["shape"], {},
                                                 truth["states"][0], {0: truth["states"][0]}),
                            tmp_path / "subject.json")
    copy = _copy_without_truth(session, tmp_path / "session")
    result = tmp_path / "result"
    left = session.cameras.names[-1]
    assert cli.main(["track", str(copy), "--subject", str(subject), "--frames", "0:2",
                     "--particles", "24", "--layers", "1", "--coupling-layers", "1",
                     "--refine", "0", "--leave-out", left, "--out", str(result),
                     "--quiet"]) == 0
    saved = read_result(result)
    assert saved.settings["tracker"]["coupling_layers"] == 1
    assert saved.settings["left_out_camera"] == left and checks.left_out_camera(saved) == left
    assert saved.settings["cameras"] == session.cameras.names[:-1]
    capsys.readouterr()
    assert cli.main(["eval", str(result), str(copy), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)["mask_iou"]
    assert figures["left_out_camera"] == left and set(figures["cross_view"]) == {left}
    assert figures["cross_view"][left] == figures["per_camera"][left]
    assert figures["overall"]["frames"] == 2 * 3  # the tracked cameras only
    assert figures["cross_view"][left]["mean"] > 0.6
    assert cli.main(["eval", str(result), str(copy)]) == 0
    out = capsys.readouterr().out
    assert f"cross-view (tracked without {left}, seen in it):" in out and "all tracked" in out
    assert cli.main(["eval", str(result), str(copy), "--cross-view"]) == 1
    assert "already the cross-view figure" in capsys.readouterr().err
    assert cli.main(["track", str(copy), "--subject", str(subject), "--leave-out", "cam9",
                     "--out", str(tmp_path / "other"), "--quiet"]) == 1
    assert "no camera named 'cam9' to leave out" in capsys.readouterr().err


def test_cross_view_tracks_again_without_each_camera(session, model, tmp_path, capsys,
                                                     monkeypatch):
    truth = session.truth
    settings = {"tracker": {"n_particles": 24, "n_layers": 1, "refine_evaluations": 0,
                            "recover_arms": False},
                "likelihood": {"level": 3},
                "subject": InitialisationResult("pca", truth["shape"], {}, truth["states"][0],
                                                {0: truth["states"][0]}).to_json()}
    saved = read_result(_result(session, model, tmp_path / "result", settings=settings))
    saved.arrays = {**saved.arrays, "frames": saved.arrays["frames"][:2],
                    "states": saved.arrays["states"][:2]}
    camera = session.cameras.names[0]
    states = checks.cross_view_track(saved, session, camera)
    assert states.shape == (2, saved.arrays["states"].shape[1])
    seen = checks.mask_agreement(session, model, truth["shape"], states, [0, 1], [camera])
    assert seen.camera_summary(camera)["mean"] > 0.6
    tracked = []

    def fake_track(saved, session, camera, progress=False):  # the plumbing, without tracking
        tracked.append(camera)
        return saved.arrays["states"]

    monkeypatch.setattr(checks, "cross_view_track", fake_track)
    assert cli.main(["eval", str(saved.path), str(session.path), "--cross-view",
                     "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)["mask_iou"]
    assert tracked == session.cameras.names
    assert set(figures["cross_view"]) == set(session.cameras.names)
    assert figures["left_out_camera"] is None


def test_leaving_out_a_camera_keeps_the_others(session):
    others = checks.session_without(session, "cam2")
    assert others.cameras.names == ["cam1", "cam3", "cam4"] and session.cameras.names[1] == "cam2"
    assert others.mask(0, "cam3") is not None and "cam2" not in others.masks_by_camera
    with pytest.raises(InputError, match="no camera named 'cam7'"):
        checks.session_without(session, "cam7")


def _projected_keypoints(saved, session) -> np.ndarray:
    """Keypoints (F, C, 33, 3) that are the result's joints projected, all seen."""
    return exact_keypoints(session.cameras, saved.joints, saved.joint_names)


def test_the_keypoint_reprojection_against_keypoints_worked_out(session, model, tmp_path,
                                                                 capsys):
    from pfmocap.vision.keypoints import JOINT_LANDMARKS, SessionKeypoints

    copy = load_session(_copy_without_truth(session, tmp_path / "session"))
    saved = read_result(_result(session, model, tmp_path / "result"))
    assert checks.keypoint_reprojection(saved, copy) is None
    frames = saved.arrays["frames"]
    points = _projected_keypoints(saved, copy)
    points[:, 0, JOINT_LANDMARKS["l_wrist"], 0] += 6.0  # cam1's left wrist 6 px off
    points[:, 1, JOINT_LANDMARKS["r_knee"], 2] = 0.2  # not seen
    SessionKeypoints(points, frames, copy.cameras.names).write(copy.path / "keypoints.npz")
    copy.forget_keypoints()
    figures = checks.keypoint_reprojection(saved, copy)
    assert figures["per_joint"]["l_wrist"]["p90_px"] == pytest.approx(6.0, abs=1e-3)
    assert figures["per_joint"]["l_elbow"]["median_px"] == pytest.approx(0.0, abs=1e-3)
    assert figures["per_camera"]["cam2"]["compared"] == 11 * len(frames)
    assert figures["overall"]["compared"] == (4 * 12 - 1) * len(frames)
    capsys.readouterr()
    assert cli.main(["eval", str(saved.path), str(copy.path)]) == 0
    assert "keypoint reprojection (px" in capsys.readouterr().out


def test_the_joints_triangulated_from_keypoints_worked_out(session, model, tmp_path, capsys):
    from pfmocap.vision.keypoints import JOINT_LANDMARKS, SessionKeypoints

    copy = load_session(_copy_without_truth(session, tmp_path / "session"))
    saved = read_result(_result(session, model, tmp_path / "result"))
    assert checks.keypoint_triangulation(saved, copy) is None
    frames = saved.arrays["frames"]
    points = _projected_keypoints(saved, copy)
    points[:, 0, JOINT_LANDMARKS["l_wrist"], 0] += 60.0  # a wrong detection: dropped
    points[:, 1:3, JOINT_LANDMARKS["r_knee"], 2] = 0.2  # seen by two cameras: not compared
    SessionKeypoints(points, frames, copy.cameras.names).write(copy.path / "keypoints.npz")
    copy.forget_keypoints()
    figures = checks.keypoint_triangulation(saved, copy)
    assert "r_knee" not in figures["per_joint"]
    assert figures["per_joint"]["l_wrist"]["compared"] == len(frames)
    assert figures["per_joint"]["l_wrist"]["p90_mm"] == pytest.approx(0.0, abs=1e-3)
    assert figures["limbs"]["compared"] == 7 * len(frames)
    moved = read_result(_result(session, model, tmp_path / "moved", shift_m=0.03))
    assert checks.keypoint_triangulation(moved, copy)["overall"]["median_mm"] == (
        pytest.approx(30.0, abs=1e-3))
    # the tracked body's landmarks lie the detector's offsets off the joints
    offsets = {j: 1000 * np.linalg.norm(v) for j, v in landmark_offsets().items()}
    landmarks = figures["landmarks"]["per_joint"]
    assert landmarks["l_ankle"]["median_mm"] == pytest.approx(offsets["l_ankle"], abs=1e-3)
    assert set(landmarks) == set(figures["per_joint"])
    capsys.readouterr()
    assert cli.main(["eval", str(saved.path), str(copy.path)]) == 0
    printed = capsys.readouterr().out
    assert "triangulated from the keypoints of 3+ cameras" in printed
    assert "the tracked body's landmarks" in printed


def test_keypoints_where_the_landmarks_are_put_the_landmarks_on_them(session, model, tmp_path):
    from pfmocap.vision.keypoints import (
        JOINT_LANDMARKS,
        SessionKeypoints,
        empty_points,
        landmark_positions,
    )

    copy = load_session(_copy_without_truth(session, tmp_path / "session"))
    saved = read_result(_result(session, model, tmp_path / "result"))
    skeleton = load_body_model("pca").skeleton_for(saved.arrays["shape"])
    names = list(JOINT_LANDMARKS)
    at = landmark_positions(skeleton, *skeleton.forward_kinematics(saved.arrays["states"]),
                            names)
    points = empty_points(len(at), len(copy.cameras))
    for c, camera in enumerate(copy.cameras):
        points[:, c, list(JOINT_LANDMARKS.values()), :2] = camera.project(at)
        points[:, c, list(JOINT_LANDMARKS.values()), 2] = 1.0
    SessionKeypoints(points, saved.arrays["frames"], copy.cameras.names).write(
        copy.path / "keypoints.npz")
    copy.forget_keypoints()
    figures = checks.keypoint_triangulation(saved, copy)
    assert figures["landmarks"]["overall"]["p90_mm"] == pytest.approx(0.0, abs=1e-3)
    assert figures["limbs"]["median_mm"] > 10  # the joints are the offsets away
