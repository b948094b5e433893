"""Jobs in fresh worker processes: results in order, errors raised here, dead workers told."""

import math
import operator
import os

import pytest

from pfmocap.parallel import WorkerPool, WorkersFailed, run_in_processes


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


def test_a_pool_keeps_its_processes_from_one_round_to_the_next():
    with WorkerPool(2) as pool:
        first = pool.map(os.getpid, [()] * 4)
        second = pool.map(os.getpid, [()] * 2)
    assert len(set(first)) == 2 and set(second) == set(first) and os.getpid() not in first
    assert first[0::2] == [second[0]] * 2  # jobs dealt out in turn, the first to worker 1


def test_a_jobs_exception_leaves_the_pool_working():
    with WorkerPool(2) as pool:
        with pytest.raises(ZeroDivisionError):
            pool.map(operator.truediv, [(1, 2), (1, 0)])
        assert pool.map(operator.truediv, [(1, 2), (3, 4), (5, 8)]) == [0.5, 0.75, 0.625]


def test_a_worker_that_dies_in_a_later_round_is_told():
    with WorkerPool(2) as pool:
        assert pool.map(abs, [(-1,), (-2,)]) == [1, 2]
        with pytest.raises(WorkersFailed, match="worker 1 of 2 ended with status 7"):
            pool.map(os._exit, [(7,)])
