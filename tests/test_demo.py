"""pfmocap demo, shortened: every step runs on the shipped clip and leaves its outputs."""

import json

from pfmocap import cli


def test_a_short_demo_leaves_every_output(tmp_path, capsys):
    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out), "--seconds", "0.15", "--particles", "40",
                     "--layers", "2", "--starts", "1", "--polish", "0"]) == 0
    for name in ("session/session.toml", "session/truth.npz", "result/tracking.npz",
                 "result/subject.json", "exports/motion.bvh", "exports/motion.c3d",
                 "exports/motion.trc", "exports/motion.json", "exports/motion.glb",
                 "report.html"):
        assert (out / name).is_file(), name
    printed = capsys.readouterr().out
    summary = json.loads(printed[printed.index("{"):])
    assert summary["frames"] >= 8 and summary["mpjpe_mm"] > 0
    assert cli.main(["demo", "--out", str(out)]) == 1  # refuses to overwrite silently
