"""Timing the paper's on-the-fly edits of a large wrinkle (Section 6)."""

from __future__ import annotations

import time

import numpy as np

__all__ = ["edit_timings"]


def edit_timings(ws, V, N, repeats: int = 20) -> dict:
    """Time single edits (depth, width, a control point) of one wrinkle of ``ws``.

    Each edit recomputes that wrinkle and moves only the vertices it touches;
    the wrinkle is set back afterwards.

    Parameters
    ----------
    ws : WrinkleSet
        The large-scale wrinkles (the one touching most vertices is edited).
    V : (n, 3) float ndarray
        Rest positions, mm.
    N : (n, 3) float ndarray
        Their unit normals.
    repeats : int
        Edits timed.

    Returns
    -------
    dict
        ``wrinkle`` (its name), ``touched`` (vertices), ``median_ms``, ``max_ms``
        and ``repeats``; empty without wrinkles.
    """
    if not ws.wrinkles or repeats <= 0:
        return {}
    # the wrinkle touching most vertices: the slowest edit
    i = int(np.argmax([len(f.ids) for f in ws.fields]))
    orig = ws.wrinkles[i]
    Vw = ws.displace(V, N)
    times = []
    for k in range(repeats):
        kind = k % 3
        if kind == 0:
            change = {"depth": orig.depth * (1.0 + 0.05 * (k % 5 + 1))}
        elif kind == 1:
            change = {"width": orig.width * (1.0 + 0.05 * (k % 5 + 1))}
        else:
            ctrl = [list(p) for p in orig.control]
            ctrl[1] = [min(max(ctrl[1][0] + 0.002 * (k % 5 + 1), 0.0), 1.0), ctrl[1][1]]
            change = {"control": ctrl}
        t0 = time.perf_counter()
        ids = ws.update(i, orig, **change)
        d = ws.displacement_at(ids)
        Vw[ids] = V[ids] + N[ids] * d[:, None]
        times.append(time.perf_counter() - t0)
    ws.update(i, orig)
    times = np.array(times) * 1e3
    return {"wrinkle": orig.name, "touched": int(len(ws.fields[i].ids)),
            "median_ms": float(np.median(times)), "max_ms": float(times.max()),
            "repeats": int(repeats)}
