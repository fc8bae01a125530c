"""Two compiled tasks side by side: the caller's thread and one helper thread.

The per-frame work (skinning, the frame update) is a few tenths of a millisecond:
shorter than an OpenMP parallel region costs on a busy machine, and OpenMP's
threads spin after each region, taking the core a renderer's threads want. Here
the work is split once into two independent tasks, each a numba function compiled
with ``nogil=True``; :func:`run_pair` runs the first on the calling thread and
hands the second to one long-lived helper thread. Each call brings its own claim:
when the helper has not taken the second task by the time the first is done (a
busy machine, the helper not yet scheduled), the caller runs it itself, so a call
never costs more than the two tasks in a row plus a few microseconds, and never
waits for a time slice.

The tasks must write disjoint outputs; their results are then the same bits as
running them one after the other.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

__all__ = ["run_pair"]


class _Helper:
    """The helper thread: takes each posted task whose claim it wins, and runs it."""

    def __init__(self) -> None:
        self._go = threading.Semaphore(0)
        self._job = None
        self._thread = threading.Thread(target=self._loop, name="skinwrinkles-pair",
                                        daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            self._go.acquire()
            fn, args, claim, done, err = self._job
            if claim.acquire(blocking=False):
                try:
                    fn(*args)
                except BaseException as e:  # handed back to the caller
                    err.append(e)
                finally:
                    done.set()

    def run(self, task0: Callable, args0: tuple, task1: Callable, args1: tuple) -> None:
        claim, done, err = threading.Lock(), threading.Event(), []
        # one assignment: the helper reads the whole job or the one before (whose
        # claim is already taken, so it skips it)
        self._job = (task1, args1, claim, done, err)
        self._go.release()
        task0(*args0)
        if claim.acquire(blocking=False):
            task1(*args1)
            return
        done.wait()
        if err:
            raise err[0]


_HELPER: list[_Helper] = []
_START = threading.Lock()


def run_pair(task0: Callable, args0: tuple, task1: Callable, args1: tuple) -> None:
    """Run ``task0(*args0)`` here and ``task1(*args1)`` beside it; return when both are done.

    Parameters
    ----------
    task0, task1 : callable
        Numba functions compiled with ``nogil=True`` (a plain Python function
        holds the GIL: it would run, but not side by side), writing disjoint
        outputs.
    args0, args1 : tuple
        Their arguments.

    Returns
    -------
    None
        The tasks write their outputs in place. An exception in ``task1`` on the
        helper is raised here.

    Examples
    --------
    >>> import numpy as np
    >>> a, b = np.zeros(3), np.zeros(3)
    >>> run_pair(np.copyto, (a, 1.0), np.copyto, (b, 2.0))
    >>> a, b
    (array([1., 1., 1.]), array([2., 2., 2.]))
    """
    if not _HELPER:
        with _START:
            if not _HELPER:
                _HELPER.append(_Helper())
    _HELPER[0].run(task0, args0, task1, args1)
