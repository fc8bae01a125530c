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

import numpy as np

__all__ = ["carve_job", "refinement_operator", "CarveWorker"]


def carve_job(payload: dict, progress: Callable[[float], None] | None = None) -> tuple:
    """Direction fields and height fields for one scene snapshot.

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
    import skinwrinkles.session.stages as pipeline
    from skinwrinkles.session.carving import fine_heights_of
    scene, body, ts = payload["scene"], payload["body"], payload["ts"]
    mp = getattr(scene, "multipart", None)
    if mp is not None and getattr(mp, "enabled", False):
        # Section 5.4: carve the part it shares a strip with first, start from its strip
        from skinwrinkles.session.carving import carve_scene
        cs = carve_scene(scene, size=payload["size"],
                         progress=None if progress is None else (lambda label, f: progress(f)))
        return ([np.asarray(f, dtype=np.float64) for f in cs.part.fields],
                [np.asarray(r.height, dtype=np.float64) for r in cs.part.results])
    fields = pipeline.direction_fields_of(scene, body, ts)
    heights = fine_heights_of(scene, body, ts, fields, size=payload["size"],
                                       progress=progress)
    return ([np.asarray(f, dtype=np.float64) for f in fields],
            [np.asarray(h, dtype=np.float64) for h in heights])


def refinement_operator(V: np.ndarray, F: np.ndarray, V2: np.ndarray):
    """Sparse P (n2, n) with ``P @ a`` = any per-vertex attribute ``a`` carried by refinement.

    Refinement (:mod:`skinwrinkles.wrinkles.refinement`) keeps the first n vertices and
    puts every new one at an edge midpoint, interpolating attributes there; so
    each new vertex lies on an original triangle and its attribute is the
    barycentric mix of that triangle's corners (exact for the piecewise-linear
    data refinement carries). The triangle is found by libigl's AABB query in
    3D (no texture-space seam to mind). Re-running the refinement to carry a
    new direction field costs seconds on the refined hand; this costs a sparse
    product.
    """
    import igl
    import scipy.sparse as sp
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    P = np.ascontiguousarray(np.asarray(V2, dtype=np.float64)[n:])
    if len(P) == 0:
        return sp.eye(n, format="csr")
    _, I, C = igl.point_mesh_squared_distance(P, V, F)
    I = np.asarray(I, dtype=np.int64).reshape(-1)
    A, B, D = V[F[I, 0]], V[F[I, 1]], V[F[I, 2]]
    e0, e1, e2 = B - A, D - A, np.asarray(C) - A
    d00, d01, d11 = (e0 * e0).sum(1), (e0 * e1).sum(1), (e1 * e1).sum(1)
    d20, d21 = (e2 * e0).sum(1), (e2 * e1).sum(1)
    den = d00 * d11 - d01 * d01
    b1 = (d11 * d20 - d01 * d21) / den
    b2 = (d00 * d21 - d01 * d20) / den
    w = np.c_[1.0 - b1 - b2, b1, b2]
    rows = np.repeat(np.arange(len(P)), 3)
    new = sp.csr_matrix((w.ravel(), (rows, F[I].ravel())), shape=(len(P), n))
    return sp.vstack([sp.eye(n, format="csr"), new]).tocsr()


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
                    from skinwrinkles.core.errors import SkinwrinklesError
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
    from skinwrinkles.core.errors import SkinwrinklesError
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
