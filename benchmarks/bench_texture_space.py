"""Texture-space helpers: libigl against the numpy code they replaced.

On the bundled hand (and a 33k-triangle domed grid): boundary edges
(``igl.boundary_facets``), corner angles (``igl.internal_angles``) and 3D areas
(``igl.doublearea``), each against the old numpy version kept as a reference in
``tests/test_texture_space.py``. Medians of ``--runs`` calls, milliseconds.

Run: ``.venv/bin/python benchmarks/bench_texture_space.py [--runs 20]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parents[1] / "tests")]

from bench_normals import domed_grid  # noqa: E402
from skinwrinkles.mesh.parts import load_part  # noqa: E402
from skinwrinkles.texture.quality import boundary_edges  # noqa: E402
from skinwrinkles.texture.quality import corner_angles as _corner_angles  # noqa: E402
from skinwrinkles.texture.quality import triangle_areas as _areas3  # noqa: E402
from test_texture_space import old_areas3, old_boundary_edges, old_corner_angles  # noqa: E402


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
    ap.add_argument("--runs", type=int, default=20)
    a = ap.parse_args()
    hand = load_part("hand")
    meshes = {"hand": (np.asarray(hand.V, float), np.asarray(hand.F, np.int64)),
              "grid 33k": domed_grid(33_000)[:2]}
    for name, (V, F) in meshes.items():
        print(f"{name}: {len(F)} triangles (median of {a.runs}, ms)   old    libigl")
        P = V[F]
        for what, old, new in [("boundary edges", lambda: old_boundary_edges(F),
                                lambda: boundary_edges(F)),
                               ("corner angles", lambda: old_corner_angles(P),
                                lambda: _corner_angles(P)),
                               ("3D areas", lambda: old_areas3(V, F), lambda: _areas3(V, F))]:
            print(f"  {what:16s} {median_ms(old, a.runs):8.2f} {median_ms(new, a.runs):8.2f}")


if __name__ == "__main__":
    main()
