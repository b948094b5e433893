"""report.html: self-contained, and drawn by a headless Chromium where there is one."""

import shutil
import subprocess

import cv2
import numpy as np
import pytest

from pfmocap import cli
from pfmocap.body import load_body_model
from pfmocap.io.results import write_result
from pfmocap.tracking.tracker import TrackResult


@pytest.fixture(scope="module")
def report(synthetic_session, tmp_path_factory):
    session = synthetic_session(frames=slice(0, 24), fps=30, noise="clean", seed=6)
    truth = session.truth
    model = load_body_model("pca")
    skeleton = model.skeleton_for(truth["shape"])
    states = truth["states"].copy()
    states[:, 1] += 0.03
    T, J = len(states), skeleton.n_joints
    result = TrackResult(frames=np.arange(T), states=states, best=states,
                         joints=skeleton.joint_positions(states),
                         log_likelihood=np.zeros(T), ess=np.full(T, 50.0),
                         spread_mm=np.ones((T, J)))
    folder = tmp_path_factory.mktemp("report")
    path = write_result(folder / "result", result, truth["shape"], skeleton.joint_names, "pca",
                        {"fps": session.fps, "seconds_per_frame": 0.25,
                         "tracker": {"strategy": "hierarchical", "n_particles": 300,
                                     "n_layers": 5}})
    assert cli.main(["report", str(path), str(session.path)]) == 0
    return path / "report.html"


def test_the_page_is_self_contained(report):
    text = report.read_text()
    assert "<script src" not in text and "Plotly" in text
    assert "MPJPE (mm)" in text and "<td>30.0</td>" in text  # the 30 mm shift, measured
    assert text.count("data:image/png;base64,") >= 3  # two stills and the plots


def test_headless_chromium_draws_it(report, tmp_path):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("Chromium is not installed (Debian: apt install chromium)")
    shot = tmp_path / "shot.png"
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                    "--disable-background-networking", f"--screenshot={shot}",
                    "--window-size=1200,1600", "--virtual-time-budget=8000",
                    report.as_uri()], check=True, capture_output=True, timeout=120)
    image = cv2.imread(str(shot))
    assert image is not None and image.std() > 5  # not a blank page
