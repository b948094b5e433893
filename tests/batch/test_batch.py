"""pfmocap batch: takes found and their options cascaded, the same results on a Dask
LocalCluster as one after another, a broken take failing alone, and a killed batch
finishing on a rerun without redoing what was done."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pfmocap import cli
from pfmocap.batch import find_takes, read_batch_config, run_batch
from pfmocap.errors import InputError

TAKES = ["P1/T1", "P1/T2", "P2/T1", "P2/T2"]
CONFIG = """\
exports = ["bvh"]
[init]
n_particles = 60
n_layers = 3
starts = 1
polish = 0
[track]
n_particles = 60
n_layers = 2
refine_evaluations = 100
heading_check = 0
"""


@pytest.fixture(scope="module")
def root(synthetic_session, tmp_path_factory):
    """Four small synthetic takes (three frames each) in Participant/Trial folders, and a
    fifth whose calibration is broken."""
    folder = tmp_path_factory.mktemp("batch") / "study"
    for k, name in enumerate(TAKES):
        session = synthetic_session(frames=slice(100 + 20 * k, 112 + 20 * k), fps=30,
                                    noise="clean", seed=k)
        shutil.copytree(session.path, folder / name)
    shutil.copytree(folder / TAKES[0], folder / "P2" / "broken")
    (folder / "P2" / "broken" / "calibration.toml").write_text("garbage [")
    (folder / "batch.toml").write_text(CONFIG)
    return folder


@pytest.fixture(scope="module")
def serial(root, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "out"
    return run_batch(root, out, workers=0, progress=False)


def _arrays(out, take):
    with np.load(out / take / "result" / "tracking.npz") as data:
        return {k: data[k] for k in data.files}


def test_takes_are_found_with_their_cascaded_options(root, tmp_path):
    config = read_batch_config(root / "batch.toml")
    (root / "P2" / "batch.toml").write_text("[track]\nn_particles = 90\n")
    try:
        config["folders"] = {"P2/T2": {"track": {"n_layers": 4}}}
        takes = {t.name: t for t in find_takes(root, config)}
    finally:
        (root / "P2" / "batch.toml").unlink()
    assert sorted(takes) == sorted(TAKES + ["P2/broken"])
    assert all(t.is_session for t in takes.values())
    assert takes["P1/T1"].options["track"]["n_particles"] == 60
    assert takes["P2/T1"].options["track"] == {**takes["P1/T1"].options["track"],
                                               "n_particles": 90}
    assert takes["P2/T2"].options["track"]["n_layers"] == 4
    assert takes["P2/T2"].options["track"]["n_particles"] == 90
    bad = tmp_path / "bad.toml"
    bad.write_text("[track]\nparticles = 3\n")
    with pytest.raises(InputError, match=r"bad.toml: \[track\] has unknown keys \['particles'\]"):
        read_batch_config(bad)
    with pytest.raises(InputError, match="no session folder or recording"):
        run_batch(tmp_path, tmp_path / "out", workers=0, progress=False)


def test_a_batch_runs_every_take_and_a_broken_one_fails_alone(serial):
    rows = {r["take"]: r for r in serial.rows}
    assert [r["take"] for r in serial.rows] == sorted(TAKES + ["P2/broken"])
    assert rows["P2/broken"]["status"] == "failed"
    assert "calibration.toml: not valid TOML" in rows["P2/broken"]["error"]
    for take in TAKES:
        assert rows[take]["status"] == "done" and rows[take]["frames"] == 3
        assert rows[take]["mpjpe_mm"] > 0 and 0 < rows[take]["mask_iou_mean"] <= 1
        for output in ("subject.json", "eval.json", "report.html", "result/motion.bvh"):
            assert (serial.out / take / output).is_file()
    with open(serial.out / "batch.csv") as stream:
        table = list(csv.DictReader(stream))
    assert [r["status"] for r in table] == [rows[r["take"]]["status"] for r in table]
    assert "not valid TOML" in table[4]["error"]
    page = (serial.out / "batch.html").read_text()
    assert 'href="P1/T1/report.html"' in page and "1 failed" in page


def test_a_local_cluster_gives_the_results_of_one_process(root, serial, tmp_path):
    on_dask = run_batch(root, tmp_path / "out", workers=2, progress=False)
    assert [(r["take"], r["status"]) for r in on_dask.rows] == \
        [(r["take"], r["status"]) for r in serial.rows]
    for take in TAKES:  # bitwise: the same seeds, the same threads
        expected, found = _arrays(serial.out, take), _arrays(on_dask.out, take)
        assert expected.keys() == found.keys()
        for key in expected:
            np.testing.assert_array_equal(found[key], expected[key], err_msg=f"{take} {key}")


def test_a_rerun_redoes_nothing(root, serial):
    stamps = {t: os.stat(serial.out / t / "result" / "tracking.npz").st_mtime_ns
              for t in TAKES}
    again = run_batch(root, serial.out, workers=0, progress=False)
    assert [r["status"] for r in again.rows] == ["skipped"] * 4 + ["failed"]  # broken last
    assert stamps == {t: os.stat(serial.out / t / "result" / "tracking.npz").st_mtime_ns
                      for t in TAKES}


def test_a_killed_batch_finishes_on_a_rerun(root, serial, tmp_path):
    out = tmp_path / "out"
    command = [sys.executable, "-c", "import sys; from pfmocap.cli import main; "
               "sys.exit(main(sys.argv[1:]))", "batch", str(root), "--out", str(out),
               "--workers", "0", "--quiet"]
    running = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    deadline = time.monotonic() + 300
    while not (out / TAKES[0] / "report.html").is_file():
        assert running.poll() is None and time.monotonic() < deadline, "the batch stopped"
        time.sleep(0.2)
    os.killpg(running.pid, signal.SIGKILL)  # mid-way: the first take done, the second begun
    running.wait()
    first = os.stat(out / TAKES[0] / "result" / "tracking.npz").st_mtime_ns
    assert not (out / TAKES[-1] / "report.html").exists()
    assert cli.main(["batch", str(root), "--out", str(out), "--workers", "0", "--quiet"]) == 1
    assert os.stat(out / TAKES[0] / "result" / "tracking.npz").st_mtime_ns == first
    for take in TAKES:
        expected, found = _arrays(serial.out, take), _arrays(out, take)
        for key in expected:
            np.testing.assert_array_equal(found[key], expected[key], err_msg=f"{take} {key}")
    with open(out / "batch.csv") as stream:
        statuses = {r["take"]: r["status"] for r in csv.DictReader(stream)}
    assert statuses[TAKES[0]] == "skipped" and statuses[TAKES[-1]] == "done"


def test_more_threads_than_cores_are_refused_unless_asked(root, tmp_path):
    cores = os.cpu_count() or 1
    with pytest.raises(InputError, match="more than the .* cores"):
        run_batch(root, tmp_path / "out", workers=cores, threads=2, progress=False)


WORKER_COMPILES = '''
import numba  # as a benchmark's main module does: imported again in each spawned worker


def compile_there():
    @numba.njit(cache=False, parallel=True)
    def total(n):
        s = 0.0
        for i in numba.prange(n):
            s += i
        return s

    return numba.config.NUMBA_NUM_THREADS, total(10)


if __name__ == "__main__":
    import os

    from distributed import Client

    from pfmocap.batch.runner import local_cluster

    with local_cluster(1, 1) as cluster, Client(cluster) as client:
        print(client.submit(compile_there).result(), os.environ.get("NUMBA_NUM_THREADS"))
'''


def test_a_worker_compiles_with_its_own_numba_threads(tmp_path):
    """A worker whose main module imports numba keeps one numba thread and can compile
    (Dask's ``env`` came after that import: numba had launched a thread a core, and
    refused to compile), and the batch's own process keeps its environment."""
    script = tmp_path / "worker_compiles.py"
    script.write_text(WORKER_COMPILES)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "(1, 45.0) None"


def worker_environment() -> dict:
    return {name: os.environ.get(name) for name in
            ("MALLOC_TRIM_THRESHOLD_", "NUMBA_NUM_THREADS", "OMP_NUM_THREADS")}


def test_workers_keep_glibcs_adaptive_malloc_and_this_process_its_environment(monkeypatch):
    """Dask's MALLOC_TRIM_THRESHOLD_ stays out of the workers (with it a 4-take batch spent
    6.3 s of system time against 1.2 without, 13 % more wall time), and the nannies'
    setting of the workers' environment is undone in this process."""
    from distributed import Client

    from pfmocap.batch.runner import local_cluster

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    before = dict(os.environ)
    with local_cluster(1, 1) as cluster, Client(cluster) as client:
        seen = client.submit(worker_environment).result()
    assert seen == {"MALLOC_TRIM_THRESHOLD_": None, "NUMBA_NUM_THREADS": "1",
                    "OMP_NUM_THREADS": "1"}
    assert dict(os.environ) == before
