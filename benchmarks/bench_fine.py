"""Time fine-scale furrow carving: both fields over the bundled hand at several sizes.

For each size, carves the hand scene's two direction fields (rasterising the
triangle-id image included) several times and prints the median, the time per
texel and the furrow counts. The paper took about 10 s for both fields (2002,
most likely at 512 x 512); the target here is 2048 x 2048 under 2 s. The first
call (numba compiling or loading its cache) is made before timing.

    .venv/bin/python benchmarks/bench_fine.py [--runs 5] [--sizes 512 1024 2048] [--square]

``--square`` carves a fully mapped unit square instead (the worst case: the
hand covers about a third of its texture, the square all of it), with two
uniform fields at 30 and 120 degrees, m = 0.5.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

import skinwrinkles.session.stages as pipeline
from skinwrinkles.wrinkles.furrows import carve_all
from skinwrinkles.scene import load_scene


def hand_fields(scene, body, ts):
    """The scene's fields; if it has none yet, two families at 30 and 120 degrees, m = 0.5."""
    if scene.field:
        return pipeline.direction_fields_of(scene, body, ts)
    from skinwrinkles.fields.direction_field import interpolate_direction_field
    ids = np.array([int(np.argmin(np.linalg.norm(ts.uv - 0.5, axis=1)))])
    return [interpolate_direction_field(body.V, body.F, ids,
                                        0.5 * np.array([[np.cos(a), np.sin(a)]]))
            for a in np.radians([30.0, 120.0])]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--sizes", type=int, nargs="+", default=[512, 1024, 2048])
    ap.add_argument("--scene", default="hand")
    ap.add_argument("--square", action="store_true", help="a fully mapped unit square")
    a = ap.parse_args()
    scene = load_scene(a.scene)
    if a.square:
        t = np.linspace(0, 1, 21)
        u, v = np.meshgrid(t, t)
        uv = np.stack([u.ravel(), v.ravel()], 1)
        idx = np.arange(441).reshape(21, 21)
        q = [idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()]
        F = np.concatenate([np.stack([q[0], q[1], q[2]], 1), np.stack([q[0], q[2], q[3]], 1)])
        fields = [np.tile(0.5 * np.array([np.cos(x), np.sin(x)]), (len(uv), 1))
                  for x in np.radians([30.0, 120.0])]
        wrap = False
        label = "unit square (every texel mapped)"
    else:
        body = pipeline.load_body(scene)
        ts = pipeline.texture_space_of(scene, body)
        uv, F, wrap = ts.uv, body.F, ts.wrap_u
        fields = hand_fields(scene, body, ts)
        label = f"{a.scene}: {len(body.V)} vertices, {len(body.F)} triangles"
    print(f"{label}, {len(fields)} fields; median of {a.runs} runs")
    carve_all(uv, F, fields, 64, seed=0, params=scene.fine, wrap_u=wrap)  # warm up
    base = None
    for size in a.sizes:
        p = dataclasses.replace(scene.fine, size=size)
        times, counts = [], None
        for _ in range(a.runs):
            t0 = time.perf_counter()
            res = carve_all(uv, F, fields, size, seed=scene.seed, params=p, wrap_u=wrap)
            times.append(time.perf_counter() - t0)
            counts = [r.n_furrows for r in res]
        med = statistics.median(times)
        per = med / (size * size) * 1e9
        base = per if base is None else base
        print(f"  {size:5d} x {size:<5d}  {med:7.3f} s  ({per:6.1f} ns/texel, "
              f"x{per / base:4.2f} of the first size per texel)  furrows {counts}  "
              f"min {min(times):.3f} s max {max(times):.3f} s")


if __name__ == "__main__":
    main()
