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


def test_overwrite_replaces_only_a_folder_pfmocap_wrote(tmp_path):
    """``check_replaceable``: an absent folder, or (with overwrite) one holding its kind's
    manifest, may be written; an existing one without overwrite, a file, or a folder of
    someone else's files is refused, and nothing is removed."""
    from pfmocap.errors import InputError
    from pfmocap.files import check_replaceable

    marks = ("tracking.npz",)
    assert check_replaceable(tmp_path / "new", "result", marks, False) == tmp_path / "new"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "tracking.npz").write_bytes(b"")
    with pytest.raises(InputError, match="already exists"):
        check_replaceable(mine, "result", marks, False)
    assert check_replaceable(mine, "result", marks, True) == mine
    theirs = tmp_path / "home"
    theirs.mkdir()
    (theirs / "thesis.tex").write_text("years of work")
    with pytest.raises(InputError, match="not a result folder pfmocap wrote"):
        check_replaceable(theirs, "result", marks, True)
    with pytest.raises(InputError, match="is a file"):
        check_replaceable(theirs / "thesis.tex", "result", marks, True)
    assert (theirs / "thesis.tex").read_text() == "years of work"


def test_no_writer_overwrites_someone_elses_folder(tmp_path, synthetic_session, capsys):
    """``--overwrite`` on a folder that is not pfmocap's: a result (written or tracked), a
    synthetic session, an imported one and a demo all refuse before any work."""
    from importlib import resources

    import numpy as np

    from pfmocap import cli
    from pfmocap.errors import InputError
    from pfmocap.io.results import write_result

    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="not a result folder"):
        write_result(theirs, None, np.zeros(1), [], "pca", {}, overwrite=True)
    session = synthetic_session(frames=slice(0, 8), fps=30, noise="clean")
    data = resources.files("pfmocap") / "data"
    for command, what in (
            (["track", str(session.path), "--out", str(theirs), "--overwrite"], "result"),
            (["synth", str(data / "131_01.bvh"), "--out", str(theirs), "--overwrite"],
             "session"),
            (["import", str(data / "pose2sim_demo"), "--out", str(theirs), "--overwrite"],
             "session"),
            (["demo", "--out", str(theirs), "--overwrite"], "demo")):
        assert cli.main(command) == 1, command
        assert f"is not a {what} folder pfmocap wrote" in capsys.readouterr().err, command
        assert sorted(p.name for p in theirs.iterdir()) == ["notes.txt"]
        assert (theirs / "notes.txt").read_text() == "keep me"


def test_an_output_file_cannot_be_a_folder(tmp_path):
    """``--out`` a folder where a file is written: refused by name (``atomic_output`` and
    the pipeline's export and report, before their work), the folder left as it was."""
    from pfmocap import pipeline
    from pfmocap.errors import InputError

    with pytest.raises(InputError, match="is a folder, not a file name"):
        with atomic_output(tmp_path):
            pass
    with pytest.raises(InputError, match=r"name the output file \(e.g. .*motion.bvh\)"):
        pipeline.export(tmp_path / "no-result", "bvh", out=tmp_path)
    with pytest.raises(InputError, match=r"report.html\)"):
        pipeline.report(tmp_path / "no-result", tmp_path / "no-session", out=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_damaged_npz_files_are_named_not_tracebacks(tmp_path):
    """``read_npz``: a truncated archive, a header claiming petabytes, Python objects, a
    missing file — each an InputError naming the file; a whole one reads back."""
    import io
    import zipfile

    import numpy as np

    from pfmocap.errors import InputError
    from pfmocap.files import read_npz, write_npz

    good = write_npz(tmp_path / "good.npz", a=np.arange(5.0), b=np.array(["x"]))
    arrays = read_npz(good, "test result")
    np.testing.assert_array_equal(arrays["a"], np.arange(5.0))
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[:len(good.read_bytes()) // 2])
    with pytest.raises(InputError, match="cut.npz: not a readable test result"):
        read_npz(cut, "test result")
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (2 ** 48,)})
    with zipfile.ZipFile(tmp_path / "huge.npz", "w") as archive:
        archive.writestr("a.npy", header.getvalue() + b"\0" * 64)
    with pytest.raises(InputError, match="huge.npz: a.npy claims 2.25e\\+15 bytes"):
        read_npz(tmp_path / "huge.npz", "test result")
    np.savez(tmp_path / "objects.npz", a=np.array([{"x": 1}], dtype=object))
    with pytest.raises(InputError, match="holds Python objects"):
        read_npz(tmp_path / "objects.npz", "test result")
    with pytest.raises(InputError, match="no such test result file"):
        read_npz(tmp_path / "absent.npz", "test result")
