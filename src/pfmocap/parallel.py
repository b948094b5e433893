"""Jobs spread over fresh Python processes of this machine, a few numba threads each.

:func:`run_in_processes` runs ``function(*job)`` for every job in ``workers`` new
interpreters (``python -m pfmocap.parallel``), the jobs dealt out in turn, each process
with its own numba and OpenMP thread count set before numba starts. Unlike
:mod:`multiprocessing`'s spawn, nothing re-imports the caller's main module, so a user's
script without an ``if __name__ == "__main__"`` guard is safe. The function must be
importable by name and the jobs and results picklable; a job's exception is raised in
the caller; a process that dies without answering raises :class:`WorkersFailed`.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

#: environment variables that set a process's threads (read when numba, OpenMP, BLAS start)
THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "MKL_NUM_THREADS")


class WorkersFailed(RuntimeError):
    """A worker process ended without its results (killed, out of memory, a crash)."""


def run_in_processes(function: Callable, jobs: list[tuple], workers: int,
                     threads: int = 1) -> list:
    """``[function(*job) for job in jobs]``, in ``workers`` processes of ``threads``
    threads each, the results in the jobs' order."""
    workers = max(1, min(workers, len(jobs)))
    environment = dict(os.environ, **{name: str(threads) for name in THREAD_VARIABLES})
    with tempfile.TemporaryDirectory(prefix="pfmocap-workers-") as folder:
        processes = []
        try:
            for w in range(workers):
                task = Path(folder) / f"task-{w}.pkl"
                task.write_bytes(pickle.dumps((function.__module__, function.__qualname__,
                                               jobs[w::workers]), pickle.HIGHEST_PROTOCOL))
                log = open(Path(folder) / f"log-{w}.txt", "wb")  # noqa: SIM115 (closed below)
                processes.append((subprocess.Popen(
                    [sys.executable, "-m", "pfmocap.parallel", str(task),
                     str(Path(folder) / f"results-{w}.pkl")], env=environment,
                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT), log))
            for process, log in processes:
                process.wait()
                log.close()
        finally:
            for process, log in processes:  # interrupted: no orphans left working
                if process.poll() is None:
                    process.kill()
                    process.wait()
                log.close()
        answers = []
        for w, (process, _) in enumerate(processes):
            results = Path(folder) / f"results-{w}.pkl"
            if process.returncode != 0 or not results.is_file():
                tail = (Path(folder) / f"log-{w}.txt").read_text(errors="replace")[-2000:]
                raise WorkersFailed(f"worker {w + 1} of {workers} ended with status "
                                    f"{process.returncode} and no results:\n{tail}")
            answers.append(pickle.loads(results.read_bytes()))
    out = [None] * len(jobs)
    for w, answer in enumerate(answers):
        for k, (ok, value) in zip(range(w, len(jobs), workers), answer, strict=True):
            if not ok:
                raise value
            out[k] = value
    return out


def _work(task: Path, results: Path) -> None:
    """A worker: the task's jobs one after another, each answer (True, result) or
    (False, the exception it raised), written when all are done."""
    import importlib

    module, name, jobs = pickle.loads(task.read_bytes())
    function = importlib.import_module(module)
    for part in name.split("."):
        function = getattr(function, part)
    answers = []
    for job in jobs:
        try:
            answers.append((True, function(*job)))
        except Exception as error:  # noqa: BLE001 (raised again in the caller)
            answers.append((False, error))
    partial = results.with_name(results.name + ".partial")
    partial.write_bytes(pickle.dumps(answers, pickle.HIGHEST_PROTOCOL))
    partial.replace(results)


if __name__ == "__main__":
    _work(Path(sys.argv[1]), Path(sys.argv[2]))
