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
