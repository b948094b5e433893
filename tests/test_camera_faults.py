"""A camera that drops frames is tracked through with the others, and one moved since the
calibration is flagged: in the session, the observation, the result and its report."""

import dataclasses
import shutil

import numpy as np
import pytest

from pfmocap import checks, cli, pipeline
from pfmocap.errors import InputError
from pfmocap.geometry.camera import CameraRig
from pfmocap.io.calibration import read_calibration_toml, write_calibration_toml
from pfmocap.io.results import read_result
from pfmocap.io.session import frame_ranges, load_session
from pfmocap.io.subject import write_subject
from pfmocap.tracking import TrackerSettings
from pfmocap.tracking.init import InitialisationResult
from pfmocap.vision.observation import observe

DROPPED = range(3, 6)  # cam2's lost frames
SETTINGS = TrackerSettings(n_particles=150, n_layers=3, refine_evaluations=200,
                           heading_check=0, seed=3)


@pytest.fixture(scope="module")
def session(synthetic_session):
    """Twelve frames of a clean synthetic session (CMU 131_01 at 30 Hz)."""
    return synthetic_session(frames=slice(0, 48), fps=30, noise="clean", seed=2,
                             shape_seed=4)


def _dropping(session, folder, frames=DROPPED, camera="cam2", count=True):
    """A copy of ``session`` whose ``camera`` lost the pictures and masks of ``frames``
    (and, without ``count``, a session.toml that does not say how many frames it has)."""
    copy = shutil.copytree(session.path, folder)
    for sub in ("frames", "masks"):
        for t in frames:
            (copy / sub / camera / f"{t:06d}.png").unlink()
    if not count:
        toml = copy / "session.toml"
        toml.write_text("\n".join(line for line in toml.read_text().splitlines()
                                  if not line.startswith("n_frames")))
    return copy


def _subject(session, folder):
    truth = session.truth
    return write_subject(InitialisationResult("pca", truth["shape"], {}, truth["states"][0],
                                              {0: truth["states"][0]}), folder)


def test_frame_ranges_are_said_in_runs():
    assert frame_ranges([9, 5, 6, 7, 12]) == "5–7, 9, 12"
    assert frame_ranges([4]) == "4" and frame_ranges([]) == ""


def test_a_session_counts_a_cameras_dropped_frames_and_leaves_one_cameras_tail(session,
                                                                                  tmp_path):
    copy = _dropping(session, tmp_path / "dropped", count=False)
    # cam1 alone filmed two more frames: not the session's
    for sub in ("frames", "masks"):
        for extra in (12, 13):
            shutil.copy(copy / sub / "cam1" / "000011.png", copy / sub / "cam1" /
                        f"{extra:06d}.png")
    loaded = load_session(copy)
    assert loaded.n_frames == session.n_frames == 12
    assert loaded.missing_pictures() == {"cam2": list(DROPPED)}
    assert loaded.picture(4, "cam2") is None and loaded.mask(4, "cam2") is None
    assert loaded.picture(4, "cam1") is not None
    with pytest.raises(InputError, match="cam2.*no image for frame 4"):
        loaded.frame(4, "cam2")


def test_a_camera_without_a_picture_sits_the_frame_out(session, tmp_path):
    from pfmocap.vision.keypoints import SessionKeypoints, empty_points

    copy = _dropping(session, tmp_path / "dropped")
    points = empty_points(session.n_frames, 4)
    points[..., 2] = 0.9  # every camera claims every landmark, dropped frames included
    points[..., :2] = 100.0
    SessionKeypoints(points, np.arange(session.n_frames), session.cameras.names).write(
        copy / "keypoints.npz")
    loaded = load_session(copy)
    observation = observe(loaded, 4)
    assert observation.seen == [True, False, True, True]
    assert observation.masks[1] is None and not observation.images[1].any()
    assert observation.images[1].shape == observation.images[0].shape
    assert np.isnan(observation.keypoints[1]).all()
    assert observe(loaded, 2).seen == [True] * 4
    for camera in loaded.cameras.names:  # a frame no camera has
        for sub in ("frames", "masks"):
            (copy / sub / camera / "000007.png").unlink(missing_ok=True)
    with pytest.raises(InputError, match="no camera has a picture of frame 7"):
        observe(load_session(copy), 7)


def test_the_tracker_tracks_through_a_cameras_dropped_frames_and_says_so(session, tmp_path,
                                                                         capsys):
    copy = _dropping(session, tmp_path / "dropped")
    subject = _subject(session, tmp_path / "subject.json")
    assert cli.main(["track", str(copy), "--subject", str(subject), "--particles", "150",
                     "--layers", "3", "--refine", "200", "--heading-check", "0",
                     "--out", str(tmp_path / "result"), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "warning: cam2 has no picture of 3 frames (3–5): tracked there with the other " \
           "3 cameras" in printed
    saved = read_result(tmp_path / "result")
    seen = saved.arrays["cameras_seen"]
    assert seen.shape == (12, 4) and not seen[3:6, 1].any() and seen.sum() == 48 - 3
    iou = saved.arrays["camera_iou"]
    assert np.isnan(iou[3:6, 1]).all() and np.nanmin(iou) > 0.6  # a good fit, every camera
    error = np.linalg.norm(saved.joints - session.truth["positions"], axis=-1)
    assert np.isfinite(saved.joints).all() and error.mean() < 0.06
    assert error[3:6].mean() < 0.06  # the three cameras hold the body there
    assert saved.settings["camera_notes"] == [printed.split("warning: ")[1].strip()]
    report = pipeline.report(tmp_path / "result", copy)
    assert "has no picture of 3 frames" in report.read_text()
    capsys.readouterr()
    assert cli.main(["eval", str(tmp_path / "result"), str(copy)]) == 0
    assert "warning: cam2 has no picture" in capsys.readouterr().out


def test_a_camera_moved_after_the_calibration_is_flagged(session, tmp_path):
    moved = shutil.copytree(session.path, tmp_path / "moved")
    rig = read_calibration_toml(moved / "calibration.toml")
    shifted = [dataclasses.replace(c, t=c.t - np.array([0.12, 0.0, 0.0]))
               if c.name == "cam2" else c for c in rig]
    write_calibration_toml(CameraRig(shifted), moved / "calibration.toml")
    subject = _subject(session, tmp_path / "subject.json")
    flagged = {}
    for name, folder in (("kept", session.path), ("moved", moved)):
        run = pipeline.track(folder, tmp_path / f"result-{name}", subject, SETTINGS,
                             progress=False)
        iou = read_result(run.path).arrays["camera_iou"]
        flagged[name] = checks.disagreeing_cameras(iou, session.cameras.names)
        assert run.notes == checks.camera_notes(np.arange(12), session.cameras.names,
                                                None, iou)
    assert flagged["kept"] == {}
    # the moved camera, and maybe the one opposite it, which sees the same sideways
    # direction, disagree; the other two do not
    assert "cam2" in flagged["moved"] and {"cam1", "cam3"}.isdisjoint(flagged["moved"])
    assert flagged["moved"]["cam2"]["median_iou"] < flagged["moved"]["cam2"][
        "others_median_iou"] - 0.1


def test_disagreement_needs_many_frames_and_three_cameras():
    names = ["a", "b", "c", "d"]
    generator = np.random.default_rng(0)
    iou = 0.85 + 0.02 * generator.standard_normal((40, 4))
    assert checks.disagreeing_cameras(iou, names) == {}
    off = iou.copy()
    off[:25, 2] -= 0.2  # 25 of 40 frames: more than half
    found = checks.disagreeing_cameras(off, names)
    assert list(found) == ["c"] and found["c"]["frames"] == 25 and found["c"]["of"] == 40
    assert found["c"]["others_median_iou"] == pytest.approx(0.85, abs=0.02)
    off[25:, 2] = np.nan  # no mask in the others: 25 of 25 measured
    assert checks.disagreeing_cameras(off, names)["c"]["of"] == 25
    brief = iou.copy()
    brief[:15, 2] -= 0.2  # 15 of 40 frames: a passing occlusion, not a moved camera
    assert checks.disagreeing_cameras(brief, names) == {}
    few = iou[:8].copy()
    few[:, 2] -= 0.3  # every frame, but only eight of them
    assert checks.disagreeing_cameras(few, names) == {}
    assert checks.disagreeing_cameras(off[:, :2], names[:2]) == {}  # two cannot outvote
    notes = checks.camera_notes(np.arange(40), names, np.ones((40, 4), bool), off)
    assert notes[0].startswith("c disagrees with the other cameras in 25 of 25 frames")
    assert "--leave-out" in notes[1] and len(notes) == 2
    off[:30, 3] -= 0.25
    notes = checks.camera_notes(np.arange(40), names, None, off)
    assert notes[2].startswith("c and d may be one camera off") and len(notes) == 4
