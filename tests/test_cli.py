import subprocess
import sys
from pathlib import Path

import pytest

import pfmocap
from pfmocap import cli
from pfmocap.errors import InputError


def test_version_flag_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"pfmocap {pfmocap.__version__}"


def test_console_script_is_installed():
    script = Path(sys.executable).with_name("pfmocap")
    out = subprocess.run([str(script), "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"pfmocap {pfmocap.__version__}"


def test_user_errors_print_a_message_not_a_traceback(capsys, monkeypatch):
    def failing(args):
        raise InputError("session folder /nowhere does not exist")

    parser = cli.build_parser()
    sub = parser._subparsers._group_actions[0]
    sub.add_parser("fail").set_defaults(handler=failing)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    assert cli.main(["fail"]) == 1
    err = capsys.readouterr().err
    assert err.strip() == "pfmocap: error: session folder /nowhere does not exist"
    assert "Traceback" not in err


def test_opensim_without_the_package_says_how_to_install_it(monkeypatch):
    import sys

    from pfmocap.osim.model import require_opensim

    monkeypatch.setitem(sys.modules, "opensim", None)  # as if not installed
    with pytest.raises(InputError, match=r"pip install 'pfmocap\[opensim\]'"):
        require_opensim()


def test_a_reader_that_stops_listening_ends_the_command_quietly():
    """`pfmocap eval … | head`: the pipe closes under the command, which stops with status
    0 and no traceback."""
    code = ("import sys\nfrom pfmocap import cli\n"
            "def flood(args):\n    for _ in range(200000):\n        print('x' * 80)\n"
            "cli._run_eval = flood\nsys.exit(cli.main(['eval', 'result', 'session']))\n")
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    assert process.stdout.readline().startswith(b"x")
    process.stdout.close()
    errors = process.stderr.read()
    assert process.wait(timeout=60) == 0 and b"Traceback" not in errors, errors


@pytest.mark.parametrize("arguments, message", [
    (["track", "s", "--out", "r", "--level", "30"], "--level: must be from 0 to 6, got 30"),
    (["track", "s", "--out", "r", "--seed", "-1"], "--seed: must be 0 or more, got -1"),
    (["track", "s", "--out", "r", "--particles", "1"], "--particles: must be 2 or more"),
    (["track", "s", "--out", "r", "--coupling-layers", "-1"],
     "--coupling-layers: must be 0 or more"),
    (["init", "s", "--out", "r", "--particles", "0"], "--particles: must be 1 or more"),
    (["init", "s", "--out", "r", "--starts", "x"], "--starts: 'x' is not a whole number"),
    (["export", "r", "--format", "bvh", "--fps", "nan"], "--fps: must be a finite number"),
    (["export", "r", "--format", "bvh", "--fps", "-5"], "--fps: must be a finite number"),
    (["synth", "c.bvh", "--out", "s", "--rig-radius", "-1"], "--rig-radius: must be a fin"),
    (["demo", "--seconds", "-1"], "--seconds: must be a finite number above 0, got -1"),
    (["calibrate", "v", "--rows", "1", "--cols", "5", "--square-mm", "30", "--out", "c"],
     "--rows: must be 2 or more"),
])
def test_values_out_of_range_are_refused_where_parsed(capsys, arguments, message):
    """Nonsense values stop at the parser with a one-line message (status 2), before any
    file is read."""
    with pytest.raises(SystemExit) as stopped:
        cli.main(arguments)
    assert stopped.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("frames", ["100:200", "2:9", "5:"])
def test_frames_outside_the_session_are_refused(synthetic_session, capsys, tmp_path, frames):
    session = synthetic_session(frames=slice(0, 12), fps=30, noise="clean")  # 3 frames
    assert session.n_frames == 3
    assert cli.main(["track", str(session.path), "--frames", frames,
                     "--out", str(tmp_path / "r")]) == 1
    assert f"--frames {frames}: the session has 3 frames (0:3)" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
