"""pfmocap synth: a session from real motion capture, with its truth."""

import hashlib

import numpy as np
import pytest

from pfmocap import cli
from pfmocap.body.pca import PcaBodyModel
from pfmocap.io.session import load_session
from pfmocap.synth.generate import make_subject, parse_frames, synthesise, truth_cameras
from pfmocap.synth.render import render, room_background
from pfmocap.vision.raster import intersection_over_union


@pytest.fixture(scope="module")
def clip(shared_data):
    return shared_data / "mocap" / "131_01.bvh"


@pytest.fixture(scope="module")
def session_path(clip, tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "session"
    code = cli.main(["synth", str(clip), "--frames", "0:60", "--fps", "60", "--noise",
                     "realistic", "--height", "1.80", "--shape-seed", "3", "--seed", "0",
                     "--out", str(out), "--quiet"])
    assert code == 0
    return out


def test_the_session_has_every_file(session_path):
    for name in ("session.toml", "calibration.toml", "truth.npz"):
        assert (session_path / name).is_file()
    session = load_session(session_path)
    assert session.n_frames == 30 and session.fps == 60 and len(session.cameras) == 4
    for camera in session.cameras.names:
        assert len(list((session_path / "frames" / camera).glob("*.png"))) == 30
        assert len(list((session_path / "masks" / camera).glob("*.png"))) == 30
        assert (session_path / "background" / f"{camera}.png").is_file()
    assert session.frame(0, 0).shape == (490, 656, 3)
    truth = session.truth
    assert truth["positions"].shape == (30, 21, 3) and truth["states"].shape[0] == 30
    assert str(truth["model"]) == "pca" and truth["shape"].shape == (28,)
    model = PcaBodyModel()
    assert model.measurements(truth["shape"])["height"] == pytest.approx(1.80, abs=1e-3)
    assert not (session_path.parent / "session.partial").exists()


def test_truth_joints_project_inside_the_masks(session_path):
    session = load_session(session_path)
    positions = session.truth["positions"]
    for index, camera in enumerate(session.cameras):
        inside = []
        for t in range(session.n_frames):
            mask = session.mask(t, index)
            pixels = np.round(camera.project(positions[t])).astype(int)
            inside += list(mask[pixels[:, 1], pixels[:, 0]])
        assert np.mean(inside) >= 0.9, (camera.name, np.mean(inside))


def test_masks_are_the_rendered_silhouettes(session_path, clip, tmp_path):
    session = load_session(session_path)
    truth = session.truth
    subject = make_subject(3, 1.80, 0)
    np.testing.assert_allclose(subject.beta, truth["shape"])
    exact = truth_cameras(truth)  # the written calibration is perturbed (realistic)
    assert not np.allclose(exact[0].R, session.cameras[0].R)
    for t in (0, 17):
        vertices = subject.model.vertices(subject.beta, truth["states"][t:t + 1],
                                          subject.clothing)[0]
        for index, camera in enumerate(exact):
            view = render(camera, vertices, subject.model.faces, subject.face_labels,
                          subject.colours, room_background(camera, np.random.default_rng(0)))
            iou = intersection_over_union(session.mask(t, index), view.mask)
            assert 0.85 < iou < 1.0, iou  # the same silhouettes, spoiled a little
    clean = load_session(synthesise(clip, tmp_path / "clean", frames=slice(0, 4), fps=60,
                                    noise="clean", height=1.80, shape_seed=3, progress=False))
    vertices = subject.model.vertices(subject.beta, clean.truth["states"][1:2],
                                      subject.clothing)[0]
    for index, camera in enumerate(clean.cameras):  # clean: exactly the silhouettes
        view = render(camera, vertices, subject.model.faces, subject.face_labels,
                      subject.colours, room_background(camera, np.random.default_rng(0)))
        np.testing.assert_array_equal(clean.mask(1, index), view.mask)


def digest(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_the_same_seed_writes_the_same_bytes(clip, tmp_path):
    runs = [synthesise(clip, tmp_path / f"run{k}", frames=slice(10, 18), fps=60, noise="hard",
                       shape_seed=1, seed=5, progress=False) for k in range(2)]
    assert digest(runs[0]) == digest(runs[1])
    other = synthesise(clip, tmp_path / "other", frames=slice(10, 18), fps=60, noise="hard",
                       shape_seed=1, seed=6, progress=False)
    assert digest(other) != digest(runs[0])


def test_bad_options_get_clear_messages(clip, tmp_path, capsys):
    assert cli.main(["synth", str(clip), "--frames", "5", "--out", str(tmp_path / "x")]) == 1
    assert "--frames must be A:B" in capsys.readouterr().err
    assert cli.main(["synth", str(clip), "--height", "3.5", "--out", str(tmp_path / "x"),
                     "--quiet"]) == 1
    assert "outside what this shape reaches" in capsys.readouterr().err
    assert cli.main(["synth", str(tmp_path / "none.bvh"), "--out", str(tmp_path / "y")]) == 1
    assert parse_frames("3:") == slice(3, None)


def test_a_rig_of_mixed_sizes_writes_each_cameras_own_pictures(synthetic_session):
    session = synthetic_session(frames=slice(0, 40), fps=10, noise="clean", rig="mixed4")
    truth = session.truth
    sizes = [(656, 490), (368, 656), (656, 490), (490, 656)]
    assert [c.size for c in session.cameras] == sizes
    assert [c.size for c in truth_cameras(truth)] == sizes
    assert truth["camera_size"].tolist() == [list(s) for s in sizes]
    plates = [session.background(c) for c in range(4)]
    for c, (width, height) in enumerate(sizes):
        assert session.frame(0, c).shape == (height, width, 3)
        assert plates[c].shape[:2] == (height, width)
        for t in range(session.n_frames):  # the whole body in every picture, portrait too
            mask = session.mask(t, c)
            assert mask.shape == (height, width) and mask.any()
            assert not (mask[0].any() or mask[-1].any() or mask[:, 0].any()
                        or mask[:, -1].any())
            pixels = np.round(session.cameras[c].project(truth["positions"][t])).astype(int)
            assert mask[pixels[:, 1], pixels[:, 0]].mean() >= 0.9
    # cameras of one size share a focal length; each size zoomed to its own pictures
    focals = [c.K[0, 0] for c in session.cameras]
    assert focals[0] == focals[2] and focals[1] != focals[0]
    assert session.subject["focal_px"] == [round(f, 1) for f in focals]


def test_frames_at_the_clips_own_rate_are_as_many_as_asked(clip):
    """``--frames 10:20`` at the clip's own 120 Hz (its file says 0.0083333 s a frame) is 10
    frames, not 9; at 60 Hz, 5."""
    from pfmocap.synth.generate import motion_states

    subject = make_subject(0, None, 0)
    assert len(motion_states(clip, slice(10, 20), 120.0, subject)[0]) == 10
    assert len(motion_states(clip, slice(10, 20), 60.0, subject)[0]) == 5
