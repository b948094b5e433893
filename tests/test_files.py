import pytest

from pfmocap.files import atomic_output


def test_the_file_appears_only_when_complete(tmp_path):
    target = tmp_path / "out" / "result.txt"
    with atomic_output(target) as temporary:
        temporary.write_text("done")
        assert not target.exists()
    assert target.read_text() == "done"
    assert [p.name for p in target.parent.iterdir()] == ["result.txt"]


def test_a_crash_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "result.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(target) as temporary:
        temporary.write_text("half")
        raise RuntimeError("crash")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["result.txt"]


def test_new_files_get_the_usual_permissions_and_old_ones_keep_theirs(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        fresh = tmp_path / "fresh.txt"
        with atomic_output(fresh) as temporary:
            temporary.write_text("x")
        assert fresh.stat().st_mode & 0o777 == 0o644
        kept = tmp_path / "kept.txt"
        kept.write_text("old")
        kept.chmod(0o640)
        with atomic_output(kept) as temporary:
            temporary.write_text("new")
        assert kept.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(umask)


def test_npz_files_are_byte_identical_and_load(tmp_path):
    import time

    import numpy as np

    from pfmocap.files import write_npz

    arrays = {"positions": np.arange(12.0).reshape(2, 2, 3), "names": np.array(["a", "bc"])}
    first = write_npz(tmp_path / "a.npz", **arrays).read_bytes()
    time.sleep(1.1)
    assert write_npz(tmp_path / "b.npz", **arrays).read_bytes() == first
    with np.load(tmp_path / "a.npz") as loaded:
        np.testing.assert_array_equal(loaded["positions"], arrays["positions"])
        assert list(loaded["names"]) == ["a", "bc"]
