"""core.concurrency.run_pair: two nogil tasks side by side, the caller taking the second
one itself when the helper thread is busy, and the helper's errors raised in the caller."""

import threading

import numpy as np
import pytest
from numba import njit

from skinwrinkles.core.concurrency import run_pair


@njit(nogil=True, cache=True)
def _fill(a, x, rounds):  # pragma: no cover (compiled)
    for _ in range(rounds):
        for i in range(a.shape[0] - 1):
            a[i] = a[i] * 0.5 + x
    a[-1] = x                                  # written last: the task is complete


@njit(nogil=True, cache=True)
def _fail(a):  # pragma: no cover (compiled)
    if a[0] < 0:
        raise ValueError("negative")


def test_both_tasks_run_and_write_their_outputs():
    for _ in range(50):
        a, b = np.zeros(1000), np.zeros(1000)
        run_pair(_fill, (a, 1.0, 3), _fill, (b, 2.0, 3))
        assert a[-1] == 1.0 and b[-1] == 2.0
        np.testing.assert_array_equal(a[:-1], 1.75)
        np.testing.assert_array_equal(b[:-1], 3.5)


def test_the_caller_runs_the_second_task_when_the_helper_is_busy():
    slow = np.zeros(1 << 16)
    started = threading.Event()

    def occupy():
        # this caller's second task keeps the helper busy for a long while
        started.set()
        run_pair(_fill, (np.zeros(4), 0.0, 1), _fill, (slow, 7.0, 20000))

    t = threading.Thread(target=occupy)
    t.start()
    started.wait()
    while True:                                 # until the helper has begun the slow task
        if slow[0] != 0.0:
            break
    a, b = np.zeros(8), np.zeros(8)
    run_pair(_fill, (a, 1.0, 1), _fill, (b, 2.0, 1))
    assert a[-1] == 1.0 and b[-1] == 2.0
    assert slow[-1] == 0.0                      # done here, not after the helper's task
    t.join()
    assert slow[-1] == 7.0


def test_an_error_in_the_second_task_reaches_the_caller():
    with pytest.raises(ValueError, match="negative"):
        for _ in range(20):                     # on the helper or here: the same error
            run_pair(_fill, (np.zeros(4), 1.0, 1), _fail, (np.full(2, -1.0),))
    run_pair(_fill, (np.zeros(4), 1.0, 1), _fail, (np.ones(2),))   # and it still works
