"""The worked example of docs/reference.md runs and prints what it says it prints; the
README's pipeline example runs on the shipped real footage."""

import contextlib
import io
import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "docs" / "reference.md"  # its worked example
NUMBER = re.compile(r"-?\d+\.?\d*")


def _blocks(language: str, document: Path = README) -> list[str]:
    """The fenced code blocks of ``document`` whose info string is ``language``."""
    blocks, current, info = [], None, ""
    for line in document.read_text().splitlines():
        if line.startswith("```"):
            if current is None:
                current, info = [], line[3:].strip()
            else:
                if info == language:
                    blocks.append("\n".join(current))
                current = None
        elif current is not None:
            current.append(line)
    return blocks


def test_worked_example_prints_what_the_readme_shows():
    code = _blocks("python")[0]
    expected = next(block for block in _blocks("") if "log p(y)" in block)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), {"__name__": "readme_example"})
    got_lines, want_lines = out.getvalue().strip().splitlines(), expected.strip().splitlines()
    assert len(got_lines) == len(want_lines)
    for got, want in zip(got_lines, want_lines, strict=True):
        assert NUMBER.sub("#", got) == NUMBER.sub("#", want)
        np.testing.assert_allclose([float(v) for v in NUMBER.findall(got)],
                                   [float(v) for v in NUMBER.findall(want)], rtol=0.02, atol=0.011)


@pytest.mark.slow
def test_the_front_doors_pipeline_example_runs(tmp_path, monkeypatch, capsys):
    """The README's Python example, from import to report, on the first 3 frames of the
    shipped footage (the only changes: those frames, and 60 particles, to be quick)."""
    import shutil
    from importlib import resources

    front_door = README.parents[1] / "README.md"
    code = next(block for block in _blocks("python", front_door) if "pipeline." in block)
    quick = code.replace('import_recording("recording/", "session/")',
                         'import_recording("recording/", "session/", frames=(0, 3))')
    quick = quick.replace("TrackerSettings(n_particles=800)",
                          "TrackerSettings(n_particles=60, n_layers=2)")
    assert quick.count("frames=(0, 3)") == 1 and quick.count("n_particles=60") == 1
    with resources.as_file(resources.files("pfmocap") / "data" / "pose2sim_demo") as footage:
        shutil.copytree(footage, tmp_path / "recording")
    monkeypatch.chdir(tmp_path)
    exec(compile(quick, "README.md", "exec"), {"__name__": "front_door_example"})
    printed = capsys.readouterr().out
    assert "3 frames" in printed
    for path in ("session/masks", "session/keypoints.npz", "result/settings.json",
                 "result/motion.bvh", "result/motion.glb", "render/diagnostics.png",
                 "result/report.html"):
        assert (tmp_path / path).exists(), path
