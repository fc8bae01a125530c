"""Many large-scale wrinkles on the bundled hand: the ``large`` command's work, medians.

    .venv/bin/python benchmarks/bench_many_wrinkles.py [--repeats N] [--counts 250 1000 5000]

For each count, a reproducible set of short wrinkles (seeded) is laid over the
hand's texture space (each centred on a random vertex's texture coordinates,
0.02 long in a random direction, d = 0.5 mm, w = 0.6 mm), and the scene's
``large_result`` is timed (what ``skinwrinkles large`` does: the adaptive
refinement, then the WrinkleSet on the refined mesh). Prints the median of
each part over the runs. The machine may be shared: medians, not means.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np


def many_wrinkles(uv: np.ndarray, count: int, seed: int = 0) -> list:
    """``count`` short wrinkles centred on random vertices' texture coordinates."""
    from skinwrinkles.wrinkles.large_scale import Wrinkle

    rng = np.random.default_rng(seed)
    out = []
    centres = uv[rng.integers(0, len(uv), count)]
    angles = rng.uniform(0.0, np.pi, count)
    for k in range(count):
        d = 0.01 * np.array([np.cos(angles[k]), np.sin(angles[k])])
        pts = [centres[k] + s * d for s in (-1.0, -1.0 / 3.0, 1.0 / 3.0, 1.0)]
        pts = [[float(np.clip(p[0], 0.0, 1.0)), float(np.clip(p[1], 0.0, 1.0))] for p in pts]
        out.append(Wrinkle(name=f"w{k}", control=pts, depth=0.5, width=0.6))
    return out


def bench(count: int, repeats: int) -> None:
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session import Session

    scene = load_scene("hand")
    session = Session(scene)
    uv = np.asarray(session.uv0)
    opts = dataclasses.replace(scene.large, wrinkles=many_wrinkles(uv, count))
    session.large_result(dataclasses.replace(opts, wrinkles=opts.wrinkles[:3]))   # compile
    total, ref, gen, res = [], [], [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = session.large_result(opts)
        total.append(time.perf_counter() - t0)
        ref.append(res.timings["refinement"])
        gen.append(res.timings["generation"])
    print(f"hand, {count:,} wrinkles: {len(session.body.F):,} -> {len(res.F):,} triangles, "
          f"levels {res.refine.levels}, {len(res.wrinkles.touched()):,} touched vertices")
    print(f"  large_result  median {np.median(total):8.3f} s  (refinement "
          f"{np.median(ref):.3f} s, WrinkleSet + displacement {np.median(gen):.3f} s; "
          f"{repeats} runs)", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", type=int, nargs="*", default=[250, 1000, 5000])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    for n in args.counts:
        bench(n, args.repeats)


if __name__ == "__main__":
    main()
