"""Result folders: written, read back, and damaged arrays or settings refused by name."""

import json

import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.files import read_npz, write_npz
from pfmocap.io.results import read_result, write_result
from pfmocap.tracking.tracker import TrackResult

T, D, J = 4, 6, 3


@pytest.fixture()
def result_folder(tmp_path):
    rng = np.random.default_rng(0)
    result = TrackResult(frames=np.arange(T), states=rng.normal(size=(T, D)),
                         best=rng.normal(size=(T, D)), joints=rng.normal(size=(T, J, 3)),
                         log_likelihood=-np.ones(T), ess=np.full(T, 50.0),
                         spread_mm=np.ones((T, J)), recoveries=[2])
    return write_result(tmp_path / "result", result, np.zeros(5), ["a", "b", "c"], "pca",
                        {"fps": 60.0, "tracker": {"n_particles": 10}})


def test_a_result_reads_back(result_folder):
    saved = read_result(result_folder)
    assert saved.joints.shape == (T, J, 3) and saved.joint_names == ["a", "b", "c"]
    assert saved.settings["fps"] == 60.0 and list(saved.arrays["recoveries"]) == [2]


def _rewritten(folder, change):
    arrays = read_npz(folder / "tracking.npz", "result")
    change(arrays)
    write_npz(folder / "tracking.npz", **arrays)


@pytest.mark.parametrize("change, message", [
    (lambda a: a.pop("states"), "missing states"),
    (lambda a: a.pop("joint_names"), "missing joint_names"),
    (lambda a: a.__setitem__("joints", np.zeros((T, J))), r"joints \(T, J, 3\)"),
    (lambda a: a.__setitem__("best", np.zeros((T, D + 1))), "best must have shape"),
    (lambda a: a.__setitem__("frames", np.arange(T + 1)), "frames must have shape"),
    (lambda a: a.__setitem__("spread_mm", np.zeros((T, J + 1))), "spread_mm must have shape"),
    (lambda a: a["states"].__setitem__((1, 2), np.nan), "states must be finite numbers"),
    (lambda a: a.__setitem__("shape", np.array(["tall"])), "shape must be finite numbers"),
    (lambda a: a.__setitem__("joint_names", np.arange(J)), "joint_names and model must be"),
])
def test_damaged_arrays_are_refused_by_name(result_folder, change, message):
    _rewritten(result_folder, change)
    with pytest.raises(InputError, match=message):
        read_result(result_folder)


@pytest.mark.parametrize("text, message", [
    ("{", "not readable settings"), ("[1]", "must be a JSON object"),
    ('{"fps": -5}', "fps must be a positive number"), ('{"fps": NaN}', "fps must be")])
def test_damaged_settings_are_refused(result_folder, text, message):
    (result_folder / "settings.json").write_text(text)
    with pytest.raises(InputError, match=message):
        read_result(result_folder)


def test_the_cli_says_what_is_wrong_with_a_result(result_folder, capsys):
    from pfmocap import cli

    (result_folder / "settings.json").write_text(json.dumps({"fps": "fast"}))
    assert cli.main(["export", str(result_folder), "--format", "bvh"]) == 1
    assert "fps must be a positive number, got 'fast'" in capsys.readouterr().err
