"""pfmocap demo, shortened: every step runs on the shipped clip and leaves its outputs."""

import json

import pytest

from pfmocap import cli
from pfmocap.tracking import TrackerSettings


def test_a_short_demo_leaves_every_output(tmp_path, capsys):
    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out), "--seconds", "0.15", "--particles", "40",
                     "--layers", "2", "--starts", "1", "--polish", "0", "--refine", "96"]) == 0
    for name in ("session/session.toml", "session/truth.npz", "result/tracking.npz",
                 "result/subject.json", "exports/motion.bvh", "exports/motion.c3d",
                 "exports/motion.trc", "exports/motion.json", "exports/motion.glb",
                 "report.html"):
        assert (out / name).is_file(), name
    printed = capsys.readouterr().out
    summary = json.loads(printed[printed.index("{"):])
    assert summary["frames"] >= 8 and summary["mpjpe_mm"] > 0
    settings = json.loads((out / "result" / "settings.json").read_text())["tracker"]
    assert settings["n_particles"] == 40 and settings["refine_evaluations"] == 96
    assert cli.main(["demo", "--out", str(out)]) == 1  # refuses to overwrite silently


def test_the_shipped_footage_is_whole():
    """The real footage ships in the package with its licence (a fresh clone has it)."""
    from importlib import resources

    footage = resources.files("pfmocap").joinpath("data", "pose2sim_demo")
    names = sorted(p.name for p in footage.joinpath("videos").iterdir())
    assert names == ["cam01.mp4", "cam02.mp4", "cam03.mp4", "cam04.mp4"]
    assert footage.joinpath("calibration", "Calib.qca.txt").is_file()
    assert "BSD 3-Clause" in footage.joinpath("LICENSE").read_text()


@pytest.mark.slow
def test_the_real_demo_runs_from_import_to_report(tmp_path, capsys):
    out = tmp_path / "demo-real"
    assert cli.main(["demo", "--real", "--frames", "4", "--out", str(out)]) == 0
    for name in ("session/session.toml", "session/keypoints.npz",
                 "session/calibration.unrefined.toml", "result/tracking.npz",
                 "exports/motion.bvh", "exports/motion.glb", "report.html"):
        assert (out / name).is_file(), name
    printed = capsys.readouterr().out
    summary = json.loads(printed[printed.rindex("\n{"):])
    assert summary["frames"] == 4
    assert min(summary["mask_iou_mean"].values()) > 0.6  # measured 0.76–0.86 (6 frames)
    assert summary["keypoints_median_px"] < 40  # measured 15
    # 100 frames: 40 mm; the landmarks are not the joint centres
    assert summary["limbs_from_triangulated_keypoints_mm"] < 80
    settings = json.loads((out / "result" / "settings.json").read_text())
    assert settings["tracker"]["n_particles"] == TrackerSettings().n_particles
