"""Readers of the PARSEC bodytrack files, on the real sequence in ../shared/data."""

import numpy as np
import pytest

from pfmocap.body.primitive import read_body_shape
from pfmocap.body.skeletons import from_bodytrack_pose
from pfmocap.errors import InputError
from pfmocap.io.bodytrack import (
    read_pose_parameters,
    read_pose_values,
    read_poses,
    write_poses,
)


def test_real_files_read(shared_data):
    folder = shared_data / "bodytrack" / "sequenceB_1"
    shape = read_body_shape(folder / "BodyShapeParameters.txt")
    assert shape.parts.shape == (10, 4) and shape.lengths.shape == (18,)
    assert shape.parts[0, 0] == 160.0 and shape.lengths[0] == pytest.approx(578.571268037074)
    assert (shape.lengths[[4, 8, 12, 16]] == 0).all()
    params = read_pose_parameters(folder / "PoseParameters.txt")
    assert params.sigma.shape == params.lower.shape == params.upper.shape == (31,)
    assert (params.lower <= params.upper).all()
    initial = read_pose_values(folder / "InitialPose.txt")
    assert initial.shape == (1, 31) and initial[0, 3] == pytest.approx(134.693)
    reference = read_pose_values(shared_data / "bodytrack" / "reference_output"
                                 / "poses_4000p_5l.txt")
    assert reference.shape == (1, 31)


@pytest.mark.parametrize("reader, text, message", [
    (read_pose_values, "1 2 3\n", "pose 1 has 3 values"),
    (read_pose_values, "\n\n", "no pose"),
    (read_pose_values, "1 x 3\n", "line 1: a value that is not a number"),
    (read_body_shape, "1 2 3", "expected 58 numbers"),
    (read_pose_parameters, " ".join(["1"] * 92), "expected 93 numbers"),
])
def test_bad_files_name_the_file_and_the_fault(tmp_path, reader, text, message):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        reader(path)
    with pytest.raises(InputError, match="cannot read"):
        reader(tmp_path / "missing.txt")


def test_several_poses_one_per_line(tmp_path):
    path = tmp_path / "poses.txt"
    rows = np.arange(62.0).reshape(2, 31)
    path.write_text("\n".join(" ".join(str(v) for v in row) for row in rows) + "\n")
    np.testing.assert_array_equal(read_pose_values(path), rows)


def test_poses_as_states_and_back(tmp_path, shared_data):
    path = shared_data / "bodytrack" / "sequenceB_1" / "InitialPose.txt"
    states = read_poses(path)
    np.testing.assert_allclose(states, from_bodytrack_pose(read_pose_values(path)))
    assert states.shape == (1, 31) and np.abs(states[0, :3]).max() < 5  # metres
    written = write_poses(tmp_path / "poses.txt", np.repeat(states, 3, axis=0))
    np.testing.assert_allclose(read_pose_values(written), np.repeat(read_pose_values(path), 3, 0),
                               rtol=1e-9, atol=1e-6)
    with pytest.raises(InputError, match="31 values"):
        write_poses(tmp_path / "bad.txt", np.zeros((2, 30)))
