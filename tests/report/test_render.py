"""pfmocap render: overlays on every camera and the diagnostic plots."""

import cv2
import numpy as np
import pytest

from pfmocap import cli
from pfmocap.body import load_body_model
from pfmocap.io.results import write_result
from pfmocap.report.overlay import FOUND, TRUE
from pfmocap.tracking.tracker import TrackResult


def test_render_draws_the_result_and_the_truth(synthetic_session, tmp_path):
    session = synthetic_session(frames=slice(0, 24), fps=30, noise="clean", seed=6)
    truth = session.truth
    model = load_body_model("pca")
    states = truth["states"].copy()
    states[:, 0] += 0.05  # the "result": the truth moved 5 cm, so both outlines show
    skeleton = model.skeleton_for(truth["shape"])
    T, J = len(states), skeleton.n_joints
    result = TrackResult(frames=np.arange(T), states=states, best=states,
                         joints=skeleton.joint_positions(states),
                         log_likelihood=-np.arange(T, dtype=float), ess=np.full(T, 50.0),
                         spread_mm=np.ones((T, J)))
    path = write_result(tmp_path / "result", result, truth["shape"], skeleton.joint_names,
                        "pca", {"fps": session.fps, "tracker": {"n_particles": 100}})
    out = tmp_path / "pictures"
    assert cli.main(["render", str(path), str(session.path), "--out", str(out), "--stills",
                     "2", "--video"]) == 0
    stills = sorted(out.glob("overlay_*.png"))
    assert len(stills) == 2 and (out / "overlay.mp4").stat().st_size > 1000
    image = cv2.imread(str(stills[0]))
    assert image.shape[0] > 200 and image.shape[1] > 300
    for colour in (FOUND, TRUE):
        assert np.all(image == colour, axis=-1).sum() > 50
    animation = (out / "skeleton3d.html").read_text()
    assert "<script src" not in animation and "Plotly" in animation
    plot = cv2.imread(str(out / "diagnostics.png"))
    assert plot is not None and plot.std() > 10


def test_render_and_report_draw_portrait_cameras_beside_landscape_ones(synthetic_session,
                                                                       tmp_path):
    session = synthetic_session(frames=slice(0, 40), fps=10, noise="clean", rig="mixed4")
    truth = session.truth
    skeleton = load_body_model("pca").skeleton_for(truth["shape"])
    states = truth["states"].copy()
    states[:, 0] += 0.05
    T, J = len(states), skeleton.n_joints
    result = TrackResult(frames=np.arange(T), states=states, best=states,
                         joints=skeleton.joint_positions(states),
                         log_likelihood=np.zeros(T), ess=np.full(T, 50.0),
                         spread_mm=np.ones((T, J)))
    path = write_result(tmp_path / "result", result, truth["shape"], skeleton.joint_names,
                        "pca", {"fps": session.fps, "tracker": {"n_particles": 100}})
    out = tmp_path / "pictures"
    assert cli.main(["render", str(path), str(session.path), "--out", str(out), "--stills",
                     "1", "--video"]) == 0
    image = cv2.imread(str(out / "overlay_000000.png"))
    cell = max(max(c.size) for c in session.cameras) // 2  # 656 px at half scale
    assert image.shape == (2 * cell, 2 * cell, 3)
    for c, camera in enumerate(session.cameras):  # each picture whole, centred in its cell
        tile = image[c // 2 * cell:(c // 2 + 1) * cell, c % 2 * cell:(c % 2 + 1) * cell]
        ys, xs = np.nonzero(tile.any(axis=-1))
        width, height = camera.size
        assert abs(np.ptp(xs) + 1 - width // 2) <= 1 and abs(np.ptp(ys) + 1 - height // 2) <= 1
        assert abs(xs.min() - (cell - width // 2) // 2) <= 1
        for colour in (FOUND, TRUE):
            assert np.all(tile == colour, axis=-1).sum() > 20, (camera.name, colour)
    video = cv2.VideoCapture(str(out / "overlay.mp4"))
    ok, first = video.read()
    assert ok and first.shape == image.shape and video.get(cv2.CAP_PROP_FRAME_COUNT) == T
    video.release()
    import av

    with av.open(str(out / "overlay.mp4")) as container:  # what browsers play
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.format.name == "yuv420p"
        assert float(stream.average_rate) == pytest.approx(session.fps, rel=0.01)
    assert cli.main(["report", str(path), str(session.path)]) == 0
    page = (path / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 3 and "MPJPE (mm)" in page
