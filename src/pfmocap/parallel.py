"""Jobs spread over fresh Python processes of this machine, a few numba threads each.

:class:`WorkerPool` starts ``workers`` new interpreters (``python -m pfmocap.parallel``),
each with its own numba and OpenMP thread count set before numba starts, and keeps them
for several rounds of jobs (:meth:`WorkerPool.map`: ``function(*job)`` for every job,
dealt out in turn), so that a second round pays no start-up. Unlike
:mod:`multiprocessing`'s spawn, nothing re-imports the caller's main module, so a user's
script without an ``if __name__ == "__main__"`` guard is safe. Jobs and answers travel
pickled through a pipe each way (:mod:`multiprocessing.connection`); a worker's own
output goes to a log, whose tail is told when it dies. The function must be importable
by name and the jobs and results picklable; a job's exception is raised in the caller; a
process that dies without answering raises :class:`WorkersFailed`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path

#: environment variables that set a process's threads (read when numba, OpenMP, BLAS start)
THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "MKL_NUM_THREADS")


class WorkersFailed(RuntimeError):
    """A worker process ended without its results (killed, out of memory, a crash)."""


@dataclass
class _Worker:
    process: subprocess.Popen
    jobs: Connection  # written here, read there
    answers: Connection  # written there, read here
    log: Path


class WorkerPool:
    """``workers`` processes of ``threads`` threads each, kept until :meth:`close` (or
    the end of a ``with`` block)."""

    def __init__(self, workers: int, threads: int = 1) -> None:
        environment = dict(os.environ, **{name: str(threads) for name in THREAD_VARIABLES})
        self._folder = tempfile.TemporaryDirectory(prefix="pfmocap-workers-")
        self._workers: list[_Worker] = []
        try:
            for w in range(max(1, workers)):
                self._workers.append(self._start(w, environment))
        except BaseException:
            self.close()
            raise

    def _start(self, w: int, environment: dict) -> _Worker:
        jobs_read, jobs_write = os.pipe()
        answers_read, answers_write = os.pipe()
        log = Path(self._folder.name) / f"log-{w}.txt"
        try:
            with open(log, "wb") as output:
                process = subprocess.Popen(
                    [sys.executable, "-m", "pfmocap.parallel", str(jobs_read),
                     str(answers_write)], env=environment, stdin=subprocess.DEVNULL,
                    stdout=output, stderr=subprocess.STDOUT,
                    pass_fds=(jobs_read, answers_write))
        except BaseException:
            for fd in (jobs_write, answers_read):
                os.close(fd)
            raise
        finally:  # the child's ends are the child's: a dead child then reads as EOF here
            os.close(jobs_read)
            os.close(answers_write)
        return _Worker(process, Connection(jobs_write, readable=False),
                       Connection(answers_read, writable=False), log)

    def map(self, function: Callable, jobs: list[tuple]) -> list:
        """``[function(*job) for job in jobs]``, the jobs dealt out to the workers in
        turn, the results in the jobs' order."""
        name = (function.__module__, function.__qualname__)
        busy = []
        for w, worker in enumerate(self._workers):
            share = jobs[w::len(self._workers)]
            if share:
                try:
                    worker.jobs.send((*name, share))
                except OSError:  # it died already: told below with its status
                    pass
                busy.append(w)
        out = [None] * len(jobs)
        failed = None
        for w in busy:
            try:
                answers = self._workers[w].answers.recv()
            except (EOFError, OSError):
                failed = failed or self._failure(w)
                continue
            for k, (ok, value) in zip(range(w, len(jobs), len(self._workers)), answers,
                                      strict=True):
                if not ok and failed is None:
                    failed = value
                out[k] = value
        if failed is not None:
            raise failed
        return out

    def _failure(self, w: int) -> WorkersFailed:
        worker = self._workers[w]
        status = worker.process.wait()
        tail = worker.log.read_text(errors="replace")[-2000:] if worker.log.is_file() else ""
        return WorkersFailed(f"worker {w + 1} of {len(self._workers)} ended with status "
                             f"{status} and no results:\n{tail}")

    def close(self, kill: bool = False) -> None:
        """Ask every worker to stop, and kill those that do not within seconds — or
        (``kill``: interrupted) at once: no orphans left working."""
        for worker in self._workers:
            if kill and worker.process.poll() is None:
                worker.process.kill()
            try:
                worker.jobs.send(None)
            except OSError:
                pass
            worker.jobs.close()
            try:
                worker.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                worker.process.kill()
                worker.process.wait()
            worker.answers.close()
        self._workers = []
        self._folder.cleanup()

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close(kill=exc[0] is not None)


def run_in_processes(function: Callable, jobs: list[tuple], workers: int,
                     threads: int = 1) -> list:
    """``[function(*job) for job in jobs]``, in ``workers`` processes of ``threads``
    threads each, the results in the jobs' order."""
    if not jobs:
        return []
    with WorkerPool(min(workers, len(jobs)), threads) as pool:
        return pool.map(function, jobs)


def _work(jobs_fd: int, answers_fd: int) -> None:
    """A worker: each round's jobs one after another, each answer (True, result) or
    (False, the exception it raised), sent when all are done; until told None."""
    import importlib

    jobs, answers = Connection(jobs_fd, writable=False), Connection(answers_fd, readable=False)
    while True:
        try:
            task = jobs.recv()
        except EOFError:  # the caller went away
            return
        if task is None:
            return
        module, name, share = task
        function = importlib.import_module(module)
        for part in name.split("."):
            function = getattr(function, part)
        out = []
        for job in share:
            try:
                out.append((True, function(*job)))
            except Exception as error:  # noqa: BLE001 (raised again in the caller)
                out.append((False, error))
        answers.send(out)


if __name__ == "__main__":
    _work(int(sys.argv[1]), int(sys.argv[2]))
