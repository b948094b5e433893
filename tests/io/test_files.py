import pytest

from pfmocap.io.files import atomic_output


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
