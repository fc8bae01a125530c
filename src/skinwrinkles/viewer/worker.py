"""The viewer's background re-carving, in a thread or in a worker process.

Furrow carving (:mod:`skinwrinkles.wrinkles.furrows`) runs compiled numba kernels that
hold Python's global interpreter lock, so carving in a thread of the viewer's
process freezes its window for as long as each kernel runs (measured: up to
0.4 s per call at 1024 texels). The viewer therefore carves in a separate
process (:class:`CarveWorker`), started once with ``python -m
skinwrinkles.viewer.worker`` and fed jobs over a pipe (length-prefixed
pickles); progress comes back as it carves. :func:`carve_job` is the one job
both paths run, so thread and process give identical bytes.
"""

from __future__ import annotations

import concurrent.futures
import os
import pickle
import struct
import subprocess
import sys
import threading
from typing import Any, Callable

from skinwrinkles.core.errors import SkinwrinklesError
from skinwrinkles.session import fine_job

__all__ = ["carve_job", "CarveWorker"]


def carve_job(payload: dict, progress: Callable[[float], None] | None = None) -> tuple:
    """Direction fields and height fields for one scene snapshot.

    Runs :func:`skinwrinkles.session.fine_job`, the recipe a
    :class:`~skinwrinkles.session.Session` carves with, so a re-carve of an
    unedited scene gives the session's arrays.

    Parameters
    ----------
    payload : dict
        ``scene`` (a snapshot), ``body``, ``ts`` (texture space), ``size`` (texels).
    progress : callable(float), optional
        Fraction of the carving done.

    Returns
    -------
    (fields, heights)
        Lists of (n0, 2) and (size, size) arrays.
    """
    return fine_job(payload["scene"], payload["body"], payload["ts"], payload["size"],
                    progress=progress)


# ------------------------------------------------------------------- framing
def _send(f, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    f.write(struct.pack("<Q", len(data)))
    f.write(data)
    f.flush()


def _recv(f) -> Any:
    head = f.read(8)
    if len(head) < 8:
        raise EOFError("the carving worker closed its pipe")
    (n,) = struct.unpack("<Q", head)
    data = f.read(n)
    if len(data) < n:
        raise EOFError("the carving worker closed its pipe")
    return pickle.loads(data)


class CarveWorker:
    """A worker process that carves; :meth:`submit` returns a Future.

    The process is started on construction and stays up for the viewer's
    session; :meth:`close` stops it. A reader thread resolves the futures and
    forwards progress, so the viewer's thread never blocks on the pipe.
    """

    def __init__(self) -> None:
        env = dict(os.environ)
        self.proc = subprocess.Popen([sys.executable, "-m", "skinwrinkles.viewer.worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self._lock = threading.Lock()
        self._jobs: dict[int, tuple[concurrent.futures.Future, Callable | None]] = {}
        self._next = 0
        self.error: str | None = None
        self._reader = threading.Thread(target=self._read, name="skinwrinkles-carve-reader",
                                        daemon=True)
        self._reader.start()

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None and self.error is None

    def submit(self, payload: dict, progress: Callable[[float], None] | None = None
               ) -> concurrent.futures.Future:
        """Send a carving job to the worker process.

        Parameters
        ----------
        payload : dict
            ``scene``, ``body``, ``ts``, ``size`` and ``fields``, the arguments of
            :func:`~skinwrinkles.session.runtime.fine_job`.
        progress : callable(float), optional
            Called (from the reader thread) with the fraction done.

        Returns
        -------
        concurrent.futures.Future
            Resolves to (fields, heights) as ``fine_job`` returns them, or fails
            with the worker's error.
        """
        fut: concurrent.futures.Future = concurrent.futures.Future()
        with self._lock:
            jid = self._next
            self._next += 1
            self._jobs[jid] = (fut, progress)
        try:
            _send(self.proc.stdin, ("carve", jid, payload))
        except (BrokenPipeError, OSError, ValueError) as e:
            self._fail(f"the carving worker is gone ({e})")
        return fut

    def _read(self) -> None:
        try:
            while True:
                msg = _recv(self.proc.stdout)
                kind, jid = msg[0], msg[1]
                with self._lock:
                    fut, progress = self._jobs.get(jid, (None, None))
                if kind == "progress":
                    if progress is not None:
                        progress(msg[2])
                    continue
                with self._lock:
                    self._jobs.pop(jid, None)
                if fut is None:
                    continue
                if kind == "done":
                    fut.set_result(msg[2])
                else:
                    cls = SkinwrinklesError if msg[2] == "user" else RuntimeError
                    fut.set_exception(cls(msg[3]))
        except (EOFError, OSError, pickle.UnpicklingError) as e:
            self._fail(f"the carving worker stopped ({e})")

    def _fail(self, why: str) -> None:
        self.error = why
        with self._lock:
            jobs, self._jobs = self._jobs, {}
        for fut, _ in jobs.values():
            if not fut.done():
                fut.set_exception(RuntimeError(why))

    def close(self) -> None:
        """Stop the worker (a carving in progress is abandoned)."""
        try:
            _send(self.proc.stdin, ("stop", -1, None))
            self.proc.stdin.close()
        except (BrokenPipeError, OSError, ValueError):
            pass
        try:
            self.proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=2.0)


def main() -> int:
    """The worker's loop: read jobs from stdin, write progress and results to stdout."""
    # the pipe is ours alone: anything printed by libraries goes to stderr
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    inp = sys.stdin.buffer
    while True:
        try:
            kind, jid, payload = _recv(inp)
        except EOFError:
            return 0
        if kind == "stop":
            return 0
        last = [-1.0]

        def progress(f, jid=jid):
            if f - last[0] >= 0.01 or f >= 1.0:  # at most ~100 messages a job
                last[0] = f
                _send(out, ("progress", jid, float(f)))
        try:
            result = carve_job(payload, progress)
        except SkinwrinklesError as e:
            _send(out, ("error", jid, "user", e.line()))
        except Exception as e:  # reported in the viewer's panel
            _send(out, ("error", jid, "bug", f"{type(e).__name__}: {e}"))
        else:
            _send(out, ("done", jid, result))


if __name__ == "__main__":
    sys.exit(main())
