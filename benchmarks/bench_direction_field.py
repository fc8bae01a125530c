"""Time the direction fields' harmonic solve: the sparse solve it replaced against libigl's.

For each field of the bundled scenes (hand and face by default) the cotangent-
Laplacian Dirichlet problem is solved both ways, several times; prints the
medians, the largest difference of the two results, and the median of the whole
``interpolate_direction_field`` call for vector and line fields. ``--grid N``
adds a bumpy N x N grid with ten constraints (a mesh of (N+1)^2 vertices).

    .venv/bin/python benchmarks/bench_direction_field.py [--runs 9] [--scenes hand face] [--grid 250]
"""

from __future__ import annotations

import argparse
import statistics
import time

import igl
import numpy as np

import skinwrinkles.session.stages as pipeline
from skinwrinkles.fields.direction_field import interpolate_direction_field, resolve_vectors
from skinwrinkles.mesh.geometry import used_vertices
from skinwrinkles.scene import load_scene
from skinwrinkles.texture.space import cotangent_matrix, dirichlet_solve


def _median(f, runs: int) -> float:
    f()                                   # first call outside the timing
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _problems(scenes):
    for name in scenes:
        scene = load_scene(name)
        body = pipeline.load_body(scene)
        ts = pipeline.texture_space_of(scene, body)
        for k, spec in enumerate(scene.field):
            ids, vec = resolve_vectors(spec, body.V, ts.uv, body.F, wrap_u=ts.wrap_u)
            _, last = np.unique(ids[::-1], return_index=True)
            keep = len(ids) - 1 - last
            yield f"{name} field {k + 1}", body.V, body.F, ids[keep], vec[keep]


def _grid(n: int):
    xs = np.linspace(0.0, 20.0, n + 1)
    X, Y = np.meshgrid(xs, xs)
    V = np.stack([X.ravel(), Y.ravel(), 2 * np.sin(X.ravel() / 3) * np.cos(Y.ravel() / 4)], 1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    rng = np.random.default_rng(0)
    ids = rng.choice(len(V), 10, replace=False)
    ang = rng.uniform(-np.pi, np.pi, 10)
    return f"grid {n} x {n}", V, F, ids, 0.5 * np.c_[np.cos(ang), np.sin(ang)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--scenes", nargs="+", default=["hand", "face"])
    ap.add_argument("--grid", type=int, default=0)
    a = ap.parse_args()
    problems = list(_problems(a.scenes)) + ([_grid(a.grid)] if a.grid else [])
    print(f"{'':16s} {'vertices':>8s} {'sparse LU':>10s} {'igl':>9s} {'max diff':>9s} "
          f"{'vector':>9s} {'line':>9s}   (medians of {a.runs} runs, s)")
    for label, V, F, ids, vec in problems:
        n = len(V)
        fixed = np.zeros(n, dtype=bool)
        fixed[ids] = True
        fixed |= ~used_vertices(F, n)
        values = np.zeros((n, 2))
        values[ids] = vec
        b = np.flatnonzero(fixed)
        F64 = F.astype(np.int64)

        def old(V=V, F=F, fixed=fixed, values=values):
            return dirichlet_solve(cotangent_matrix(V, F), fixed, values)

        def new(V=V, F=F64, b=b, values=values):
            return igl.harmonic(V, F, b, values[b], 1)

        def whole(line, V=V, F=F, ids=ids, vec=vec):
            return lambda: interpolate_direction_field(V, F, ids, vec, line=line)

        diff = float(np.abs(old() - new()).max())
        t_old, t_new = _median(old, a.runs), _median(new, a.runs)
        t_vec, t_line = _median(whole(False), a.runs), _median(whole(True), a.runs)
        print(f"{label:16s} {n:8d} {t_old:10.4f} {t_new:9.4f} {diff:9.1e} "
              f"{t_vec:9.4f} {t_line:9.4f}")


if __name__ == "__main__":
    main()
