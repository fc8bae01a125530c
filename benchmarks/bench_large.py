"""Large-scale wrinkles: refinement, full regeneration and single-edit times (medians).

    .venv/bin/python benchmarks/bench_large.py [--repeats N] [SCENE ...]

For each scene (default: hand and face): the adaptive refinement around its
wrinkles (triangles before -> after), a full regeneration of every wrinkle on
the refined mesh (WrinkleSet + displacement), and single edits of the wrinkle
touching most vertices (depth, width, a control point), each recomputing only
that wrinkle and moving only its vertices. The paper: the hand's 4,000
triangles refined to about 34,000, wrinkles "generated on the fly".
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def bench(name: str, repeats: int) -> None:
    from skinwrinkles.session import edit_timings
    from skinwrinkles.wrinkles.large_scale import WrinkleSet
    from skinwrinkles.wrinkles.generation import apply_large_wrinkles
    from skinwrinkles.session.stages import load_body, texture_space_of
    from skinwrinkles.wrinkles.refinement import RefineReport, refine_mesh
    from skinwrinkles.scene import load_scene

    scene = load_scene(name)
    body = load_body(scene)
    ts = texture_space_of(scene, body)
    opts = scene.large
    # compile the kernels once outside the timings
    apply_large_wrinkles(body.V, body.F, ts.uv, opts, wrap_u=ts.wrap_u)
    rep = RefineReport()
    t_ref, (V, F, UV, _) = median_time(
        lambda: refine_mesh(body.V, body.F, ts.uv, opts.wrinkles, opts, wrap_u=ts.wrap_u,
                            report=rep), repeats)
    res = apply_large_wrinkles(body.V, body.F, ts.uv, opts, wrap_u=ts.wrap_u)
    N = res.normals

    def regenerate():
        ws = WrinkleSet(V, F, UV, opts.wrinkles, opts, wrap_u=ts.wrap_u)
        return ws.displace(V, N)

    t_gen, _ = median_time(regenerate, repeats)
    edit = edit_timings(res.wrinkles, res.V, N, repeats=max(30, 3 * repeats))
    print(f"{name}: {len(body.F):,} -> {len(F):,} triangles ({len(body.V):,} -> {len(V):,} "
          f"vertices), {len(opts.wrinkles)} wrinkles touching "
          f"{len(res.wrinkles.touched()):,} vertices")
    print(f"  refinement          median {t_ref:8.3f} s   ({repeats} runs)")
    print(f"  full regeneration   median {t_gen * 1e3:8.2f} ms  ({repeats} runs)")
    print(f"  single edit         median {edit['median_ms']:8.2f} ms  (max {edit['max_ms']:.2f}; "
          f"'{edit['wrinkle']}', {edit['touched']:,} vertices, {edit['repeats']} edits)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=["hand", "face"])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    for name in args.scenes:
        bench(name, args.repeats)


if __name__ == "__main__":
    main()
