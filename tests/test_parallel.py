"""Jobs in fresh worker processes: results in order, errors raised here, dead workers told."""

import math
import operator
import os

import pytest

from pfmocap.parallel import WorkersFailed, run_in_processes


def test_results_come_back_in_the_jobs_order():
    assert run_in_processes(math.factorial, [(n,) for n in range(7)], workers=3) == \
        [math.factorial(n) for n in range(7)]


def test_each_worker_starts_with_its_thread_count():
    assert run_in_processes(os.getenv, [("NUMBA_NUM_THREADS",), ("OMP_NUM_THREADS",)],
                            workers=2, threads=1) == ["1", "1"]


def test_a_jobs_exception_is_raised_here():
    with pytest.raises(ZeroDivisionError):
        run_in_processes(operator.truediv, [(1, 2), (1, 0)], workers=2)


def test_a_worker_that_dies_is_told_with_its_status():
    with pytest.raises(WorkersFailed, match="status 3"):
        run_in_processes(os._exit, [(3,)], workers=1)
