"""Per-frame vertex normals on ~33k triangles: libigl vs the compiled per-frame path.

The per-frame update (:class:`skinwrinkles.dynamics.frame.FrameUpdater`) needs
area-weighted unit normals of the same triangulation every frame. Two ways:
``igl.per_vertex_normals`` (through :func:`skinwrinkles.mesh.geometry.vertex_normals`)
and the frame's compiled kernels (face normals, then a fixed vertex-face
gather, precomputed once). Medians over ``--runs`` calls; both agree to 1e-12.

Run: ``.venv/bin/python benchmarks/bench_normals.py [--runs 50]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from skinwrinkles.dynamics.frame import FrameUpdater
from skinwrinkles.mesh.geometry import vertex_normals


def domed_grid(triangles: int):
    n = int(round(np.sqrt(triangles / 2))) + 1
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    UV = np.c_[u.ravel(), v.ravel()]
    x, y = (UV[:, 0] - 0.5) * 100, (UV[:, 1] - 0.5) * 100
    V = np.c_[x, y, 25 * np.exp(-(x ** 2 + y ** 2) / 40 ** 2)]
    idx = np.arange(n * n).reshape(n, n)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.r_[np.c_[a, b, d], np.c_[a, d, c]].astype(np.int64)
    return V, F, UV


def median_ms(fn, runs: int) -> float:
    fn()
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--triangles", type=int, default=33_000)
    a = ap.parse_args()
    V, F, UV = domed_grid(a.triangles)
    up = FrameUpdater(V, F, UV)
    t_compiled = median_ms(lambda: up.update(V), a.runs)   # shrinkage is empty: normals only
    t_igl = median_ms(lambda: vertex_normals(V, F), a.runs)
    diff = np.abs(up.update(V).N - vertex_normals(V, F)).max()
    print(f"{len(F)} triangles, {len(V)} vertices, median of {a.runs}")
    print(f"  igl.per_vertex_normals     {t_igl:7.2f} ms")
    print(f"  FrameUpdater (compiled)    {t_compiled:7.2f} ms   max |difference| {diff:.1e}")


if __name__ == "__main__":
    main()
