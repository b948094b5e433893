"""subject.json: written, read back, and every damaged value refused by name."""

import json

import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.io.subject import read_subject, write_subject
from pfmocap.tracking.init import InitialisationResult


@pytest.fixture()
def subject_file(tmp_path):
    subject = InitialisationResult("pca", np.array([0.5, -1.0]), {"height": 1.74},
                                   np.arange(5.0), {0: np.arange(5.0), 3: np.ones(5)}, 12.5)
    return write_subject(subject, tmp_path / "subject.json")


def test_a_subject_reads_back(subject_file):
    again = read_subject(subject_file)
    assert again.model == "pca" and again.measurements == {"height": 1.74}
    np.testing.assert_array_equal(again.shape, [0.5, -1.0])
    np.testing.assert_array_equal(again.initial_state, np.arange(5.0))
    assert sorted(again.frame_states) == [0, 3] and again.seconds == 12.5


@pytest.mark.parametrize("change, message", [
    (lambda d: d["initial_state"].__setitem__(2, float("nan")), r"initial_state\[2\] must "),
    (lambda d: d["shape"].__setitem__(0, float("inf")), r"shape\[0\] must be a finite"),
    (lambda d: d.__setitem__("shape", "big"), "shape must be a list"),
    (lambda d: d.__setitem__("initial_state", []), "initial_state must be a list"),
    (lambda d: d["initial_state"].__setitem__(0, True), r"initial_state\[0\]"),
    (lambda d: d.__setitem__("model", 3), "model must be a name"),
    (lambda d: d["measurements"].__setitem__("height", "tall"), "measurements.height"),
    (lambda d: d.__setitem__("measurements", [1]), "measurements must be an object"),
    (lambda d: d["frame_states"].__setitem__("0", [1.0, 2.0]), "frame_states.0 has 2 values"),
    (lambda d: d["frame_states"].__setitem__("first", [0.0] * 5), "not a frame number"),
    (lambda d: d.__setitem__("seconds", None), "seconds must be a finite number"),
    (lambda d: d.pop("shape"), "missing shape"),
])
def test_a_damaged_subject_is_refused_by_name(subject_file, change, message):
    data = json.loads(subject_file.read_text())
    change(data)
    subject_file.write_text(json.dumps(data))
    with pytest.raises(InputError, match=message):
        read_subject(subject_file)


@pytest.mark.parametrize("content, message", [
    ("[1, 2]", "holds a JSON object, not list"), ("{", "not valid JSON"),
    ("[" * 100000, "not valid JSON"), (b"\xff\xfe\x00", "cannot read the subject file")])
def test_what_is_not_a_subject_file_is_refused(tmp_path, content, message):
    path = tmp_path / "subject.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    with pytest.raises(InputError, match=message):
        read_subject(path)
    with pytest.raises(InputError, match="cannot read the subject file"):
        read_subject(tmp_path)  # a folder
    with pytest.raises(InputError, match="no such subject file"):
        read_subject(tmp_path / "missing.json")
