"""``skinwrinkles large SCENE --out DIR``: large-scale wrinkles, refined and wrinkled meshes.

Writes ``refined.obj`` (the mesh refined around the wrinkles, before
displacement), ``wrinkled.obj`` (displaced by the wrinkles' shape function) and
``large.json`` (vertex and triangle counts before and after, the vertices each
wrinkle touches, and the timings of the refinement, of a full regeneration and
of a single edit of one wrinkle).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", metavar="SCENE", help="scene file or bundled scene name")
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")
    parser.add_argument("--no-refine", action="store_true",
                        help="skip the adaptive refinement (overrides large.refine)")
    parser.add_argument("--edits", type=int, default=20, metavar="N",
                        help="single edits to time (default 20; 0 skips the timing)")


def edit_timings(ws, V, N, repeats: int = 20) -> dict:
    """Time single edits (depth, width, a control point) of one wrinkle of ``ws``.

    Each edit recomputes that wrinkle and moves only the vertices it touches;
    the wrinkle is set back afterwards. Returns the median and worst in ms.
    """
    import time

    import numpy as np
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


def run(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from skinwrinkles.core.errors import UsageError
    from skinwrinkles.wrinkles.large_scale import displaced_normals
    from skinwrinkles.wrinkles.generation import apply_large_wrinkles
    from skinwrinkles.io.meshes import save_mesh
    from skinwrinkles.io.output import OutputDir, save_json
    from skinwrinkles.session.stages import load_body, texture_space_of
    from skinwrinkles.scene import load_scene

    if args.edits < 0:
        raise UsageError(f"--edits must be 0 or more, got {args.edits}", place="--edits",
                         fix="give a whole number such as 20")
    scene = load_scene(args.scene)
    opts = scene.large
    if args.no_refine:
        opts = dataclasses.replace(opts, refine=False)
    body = load_body(scene)
    ts = texture_space_of(scene, body)
    attrs = {}
    part = body.part
    if part is not None:
        if getattr(part, "weights", None) is not None and np.size(part.weights):
            attrs["weights"] = part.weights
        for name, delta in (getattr(part, "targets", None) or {}).items():
            attrs[f"target:{name}"] = delta
    res = apply_large_wrinkles(body.V, body.F, ts.uv, opts, wrap_u=ts.wrap_u, attributes=attrs)
    edit = edit_timings(res.wrinkles, res.V, res.normals, args.edits)
    report = {
        "scene": scene.name,
        "source": body.source,
        "vertices_before": int(len(body.V)), "triangles_before": int(len(body.F)),
        "vertices_after": int(len(res.V)), "triangles_after": int(len(res.F)),
        "refined": bool(opts.refine),
        "triangles_per_level": res.refine.levels,
        "wrap_u": bool(ts.wrap_u),
        "band_w": opts.band, "refine_fraction": opts.refine_fraction,
        "wrinkles": [{"name": w.name, "depth_mm": w.depth, "width_mm": w.width, "r": w.r,
                      "taper_mm": w.taper_mm, "touched_vertices": int(len(f.ids)),
                      "min_displacement_mm": float(f.profile.min()) if len(f.ids) else 0.0}
                     for w, f in zip(res.wrinkles.wrinkles, res.wrinkles.fields)],
        "touched_vertices": int(len(res.wrinkles.touched())),
        "max_abs_displacement_mm": float(np.abs(res.wrinkles.displacement()).max())
        if len(res.V) else 0.0,
        "timings": {"refinement_s": res.timings["refinement"],
                    "generation_s": res.timings["generation"],
                    "single_edit": edit},
        "paper": {"hand": "about 4,000 triangles refined to about 34,000; d and w 0.5 to 1 mm",
                  "face": "about 20,000 triangles; d and w 2 to 12 mm, r = 0"},
    }
    with OutputDir(args.out, "large") as out:
        save_mesh(out.path("refined.obj"), res.V, res.F, UV=res.UV)
        save_mesh(out.path("wrinkled.obj"), res.wrinkled, res.F, UV=res.UV,
                  N=displaced_normals(res.V, res.wrinkled, res.F, res.normals))
        save_json(out.path("large.json"), report)
    print(f"{scene.name}: {len(body.F):,} -> {len(res.F):,} triangles, "
          f"{len(opts.wrinkles)} wrinkles touching {report['touched_vertices']:,} vertices; "
          f"refinement {res.timings['refinement']:.2f} s, generation "
          f"{res.timings['generation'] * 1e3:.1f} ms"
          + (f", single edit {edit['median_ms']:.2f} ms" if edit else ""))
    print(f"wrote {', '.join(out.written)} to {args.out}")
    return 0
