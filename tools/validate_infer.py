"""Validate ``skinwrinkles infer`` on the ICT-FaceKit forehead (issue 15, item 5).

For each brow expression, the shape's offsets are low-passed at a 30 mm
cut-off (the forehead experiment's implicit Laplacian smoothing), only that
smooth motion is given to :func:`skinwrinkles.inference.infer.infer`, and:

* the mean ripple height (shape minus its low-passed self, along the normal)
  along each inferred wrinkle's polyline is reported (furrows: negative);
* the inferred wrinkles, displaced with M(s / s_full; r) (s the shrinkage
  across each wrinkle, Equations 4 and 5 with the s_full gain), are compared
  with the real scan (mean distance both ways over the forehead, as
  ``skinwrinkles forehead`` measures it), beside the smooth motion alone and
  the hand-placed wrinkles of ``scenes/forehead.toml``.

Run: ``PYTHONPATH=src .venv/bin/python tools/validate_infer.py [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np

from skinwrinkles.dynamics.modulation import modulation
from skinwrinkles.dynamics.shrinkage import ShrinkageOperator
from skinwrinkles.experiments.forehead import (ForeheadOptions, forehead_mask, low_pass, measure,
                                               ripple_field)
from skinwrinkles.inference.infer import InferOptions, infer
from skinwrinkles.mesh.geometry import vertex_normals
from skinwrinkles.mesh.ict import load_ict
from skinwrinkles.scene import load_scene
from skinwrinkles.texture.raster import rasterize_attribute, sample_image
from skinwrinkles.wrinkles.large_scale import LargeOptions, WrinkleSet, vertex_metric

EXPRESSIONS = {
    "brow_raise": ("browInnerUp_L", "browInnerUp_R", "browOuterUp_L", "browOuterUp_R"),
    "frown": ("browDown_L", "browDown_R"),
    "inner_raise": ("browInnerUp_L", "browInnerUp_R"),
    "outer_raise": ("browOuterUp_L", "browOuterUp_R"),
}


def displaced(fh, wrinkles, s_full, large):
    """The smooth pose with the wrinkles displaced by M(s / s_full; r) (no refinement)."""
    V, F, UV = fh.V, fh.F, fh.UV
    moved = V + fh.Ds
    if not wrinkles:
        return moved
    ws = WrinkleSet(V, F, UV, wrinkles, large, metric=fh.G)
    amp = []
    for wr, f, sf in zip(ws.wrinkles, ws.fields, s_full):
        if len(f.ids) == 0:
            amp.append(1.0)
            continue
        s = ShrinkageOperator(UV, F, f.tangent, vertices=f.ids)(moved, V)
        amp.append(modulation(np.asarray(s) / sf, wr.r))
    return ws.displace(moved, vertex_normals(moved, F), amp)


class FH:
    pass


def run(name, shapes_of, V, F, UV, G, o, hand, large, opts):
    D = sum(shapes_of[k] for k in EXPRESSIONS[name] if k in shapes_of)
    fh = FH()
    fh.V, fh.F, fh.UV, fh.G, fh.D = V, F, UV, G, D
    fh.Ds = low_pass(V, F, D, o.cutoff)
    fh.r = ripple_field(V, F, D, fh.Ds)
    fh.mask = forehead_mask(V, F, o.y_min)
    fh.y_min = o.y_min
    fh.target = V + D
    t0 = time.perf_counter()
    res = infer(V, F, UV, [V + fh.Ds], opts)
    secs = time.perf_counter() - t0
    rimg = rasterize_attribute(UV, F, fh.r, 512)
    wr = res.scene_wrinkles()
    sf = [iw.s_full for iw in res.wrinkles for _ in iw.control_points_uv]
    per = []
    for iw in res.wrinkles:
        per.append({"name": iw.name, "ripple_mm": float(np.nanmean(sample_image(rimg, iw.polyline_uv))),
                    "depth": iw.depth, "width": iw.width, "s_full": iw.s_full,
                    "length_mm": float(np.linalg.norm(np.diff(iw.polyline, axis=0), axis=1).sum())})
    # weighted by length: the mean ripple along all the wrinkles
    L = np.array([p["length_mm"] for p in per]) if per else np.zeros(0)
    mean_ripple = float(np.sum(L * [p["ripple_mm"] for p in per]) / L.sum()) if per else float("nan")

    def dist(Vg):
        return measure(fh, Vg, F, V)["forehead"]["both"]["mean"]

    out = {"expression": name, "infer_seconds": secs, "wrinkles": per,
           "mean_ripple_along_mm": mean_ripple,
           "distance_smooth_mm": dist(V + fh.Ds),
           "distance_inferred_mm": dist(displaced(fh, wr, sf, large))}
    if name == "brow_raise":
        out["distance_hand_mm"] = dist(displaced(fh, hand, [1.0] * len(hand), large))
    return out, res, fh


def hand_check(frames: int = 24, threshold: float = 0.08) -> dict:
    """The hand: how much fist and spread compress the skin across each hand-placed joint wrinkle.

    For each ``[[large.wrinkles]]`` of ``scenes/hand.toml`` (at its middle), the
    stretch of the skin across the wrinkle (along the finger) in every frame of
    the scene's fist-and-spread animation; then what ``infer`` finds with a
    joint-sized wavelength (3 mm), and each inferred wrinkle's mean distance to
    the nearest hand-placed one (on the rest surface).
    """
    import dataclasses

    from skinwrinkles.inference.compression import stretch_along, to_vertices, triangle_metrics
    from skinwrinkles.inference.scenes import infer_scene
    from skinwrinkles.inference.tracing import surface_points
    from skinwrinkles.session import Session
    hand = load_scene("hand")
    s = Session(dataclasses.replace(hand, large=dataclasses.replace(hand.large, wrinkles=[])),
                carve=False)
    V, F, UV = s.V, s.F, s.UV
    times = s.times(frames)
    P = np.stack([s.deformed(float(t)) for t in times])
    G0 = to_vertices(triangle_metrics(V, F, UV), V, F)
    Gp = to_vertices(triangle_metrics(P, F, UV), V, F)
    joints = []
    for w in hand.large.wrinkles:
        C = np.asarray(w.control)
        mid = 0.125 * C[0] + 0.375 * C[1] + 0.375 * C[2] + 0.125 * C[3]
        t = C[3] - C[0]
        v = int(np.argmin(np.linalg.norm(UV - mid, axis=1)))
        g = G0[v]
        n = np.array([-(g[0, 1] * t[0] + g[1, 1] * t[1]), g[0, 0] * t[0] + g[0, 1] * t[1]])
        st = np.array([float(stretch_along(G0[v], Gp[k, v], n)) for k in range(len(P))])
        joints.append({"name": w.name, "least_stretch_across": float(st.min()),
                       "at_time_s": float(times[int(np.argmin(st))]),
                       "largest_stretch_across": float(st.max()),
                       "compressed": bool(1.0 - st.min() >= threshold)})
    t0 = time.perf_counter()
    _, res, info = infer_scene(hand, InferOptions(wavelength=3.0, min_length=2.0,
                                                  threshold=threshold), frames=frames)
    secs = time.perf_counter() - t0

    def bez(C, t):
        t = t[:, None]
        C = np.asarray(C)
        return ((1 - t) ** 3) * C[0] + 3 * ((1 - t) ** 2) * t * C[1] + \
            3 * (1 - t) * t ** 2 * C[2] + t ** 3 * C[3]
    placed = {w.name: surface_points(res.grid, bez(w.control, np.linspace(0, 1, 20)), V, F, UV)
              for w in hand.large.wrinkles}
    found = []
    for iw in res.wrinkles:
        d = {k: float(np.min(np.linalg.norm(Q[:, None] - iw.polyline[None], axis=2), axis=1).mean())
             for k, Q in placed.items()}
        k = min(d, key=d.get)
        found.append({"name": iw.name, "pose_time_s": float(times[iw.pose]),
                      "length_mm": iw.record()["length_mm"], "nearest_hand_placed": k,
                      "mean_distance_mm": d[k]})
    return {"joints": joints, "compressed_joints": int(sum(j["compressed"] for j in joints)),
            "inferred": found, "infer_seconds": secs, "vertices": info["vertices"]}


FACE_EXPRESSIONS = {
    "nose_sneer": ("noseSneer_L", "noseSneer_R"),
    "eye_squint": ("eyeSquint_L", "eyeSquint_R"),
    "cheek_squint": ("cheekSquint_L", "cheekSquint_R"),
    "smile": ("mouthSmile_L", "mouthSmile_R"),
}


def face_check(folder: str, names=None, cutoff: float = 30.0, figures: str | None = None) -> list:
    """Other expressions, on the kit's whole face (9,409 vertices, eyes and mouth open).

    The face is mapped as ``infer --rest`` maps a mesh file (the defaults for a
    face with holes); each expression's offsets are low-passed at ``cutoff`` and
    only that smooth motion is inferred from. The ripple along the wrinkles and
    the distances (both ways, over the vertices the expression moves by more
    than 0.5 mm, off the boundary) are measured as for the forehead.
    """
    from skinwrinkles.experiments.compare import vertex_to_surface
    from skinwrinkles.mesh.ict import load_ict_full
    from skinwrinkles.texture.space import texture_map
    V, F, _, _ = load_ict_full(folder, shapes=(), face_only=True)
    z = np.load(f"{folder}/expressions.npz")
    ts = texture_map(V, F, return_space=True)
    UV = ts.uv
    G = vertex_metric(V, F, UV)
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    u, cnt = np.unique(E, axis=0, return_counts=True)
    border = np.zeros(len(V), bool)
    border[u[cnt == 1].ravel()] = True
    rows = []
    for name in names or FACE_EXPRESSIONS:
        D = np.zeros_like(V)
        for k in FACE_EXPRESSIONS[name]:
            idx, d = z[f"{k}__idx"], z[f"{k}__delta"].astype(np.float64) * 10.0
            keep = idx < len(V)
            D[idx[keep]] += d[keep]
        fh = FH()
        fh.V, fh.F, fh.UV, fh.G, fh.D = V, F, UV, G, D
        fh.Ds = low_pass(V, F, D, cutoff)
        fh.r = ripple_field(V, F, D, fh.Ds)
        mask = (np.linalg.norm(D, axis=1) > 0.5) & ~border
        t0 = time.perf_counter()
        res = infer(V, F, UV, [V + fh.Ds], InferOptions())
        secs = time.perf_counter() - t0
        rimg = rasterize_attribute(UV, F, fh.r, 1024)
        wr = res.scene_wrinkles()
        sf = [iw.s_full for iw in res.wrinkles for _ in iw.control_points_uv]
        L = np.array([np.linalg.norm(np.diff(iw.polyline, axis=0), axis=1).sum()
                      for iw in res.wrinkles])
        rip = np.array([np.nanmean(sample_image(rimg, iw.polyline_uv)) for iw in res.wrinkles])
        T = V + D

        def dist(Vg):
            a = vertex_to_surface(Vg, T, F)[mask]
            b = vertex_to_surface(T, Vg, F)[mask]
            return float(np.mean(np.concatenate([a, b])))
        row = {"expression": name, "wrinkles": len(res.wrinkles), "infer_seconds": secs,
               "mean_ripple_along_mm": float(np.sum(L * rip) / L.sum()) if len(L) else None,
               "per_wrinkle_ripple_mm": rip.tolist(),
               "distance_smooth_mm": dist(V + fh.Ds),
               "distance_inferred_mm": dist(displaced(fh, wr, sf, LargeOptions()))}
        rows.append(row)
        mr = row["mean_ripple_along_mm"]
        print(f"face {name}: {row['wrinkles']} wrinkles, mean ripple along them "
              f"{'-' if mr is None else f'{mr:+.3f}'} mm; distance smooth "
              f"{row['distance_smooth_mm']:.4f} -> inferred {row['distance_inferred_mm']:.4f} mm; "
              f"infer {secs:.2f} s ({len(V)} vertices)")
        if figures:
            from pathlib import Path

            from skinwrinkles.inference.figures import compression_figure
            Path(figures).mkdir(parents=True, exist_ok=True)
            compression_figure(Path(figures) / f"face_{name}_ripples.png", UV, F,
                               res.vertex_compression[0], res.vertex_direction[0], res.wrinkles,
                               f"face {name}: filtered-away ripples, inferred wrinkles",
                               background=fh.r)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--figures", help="folder for the compression maps")
    ap.add_argument("--only", nargs="*", help="expressions (default all)")
    ap.add_argument("--hand", action="store_true", help="also the hand's joint wrinkles")
    ap.add_argument("--face", metavar="ICT_FOLDER", help="also other expressions on the whole "
                    "face (the kit's folder, e.g. ../shared/data/ict-facekit)")
    a = ap.parse_args(argv)
    o = ForeheadOptions()
    V, F, shapes, _ = load_ict("forehead")
    sc = load_scene("forehead")
    from skinwrinkles.experiments.forehead import forehead_uv
    UV = forehead_uv(V, F)
    G = vertex_metric(V, F, UV)
    opts = InferOptions()
    rows = []
    for name in a.only or EXPRESSIONS:
        if not all(k in shapes for k in EXPRESSIONS[name]):
            print(f"{name}: shapes missing from the extract, skipped")
            continue
        row, res, fh = run(name, shapes, V, F, UV, G, o, sc.large.wrinkles, sc.large, opts)
        rows.append(row)
        extra = f", hand-placed {row['distance_hand_mm']:.4f}" if "distance_hand_mm" in row else ""
        print(f"{name}: {len(row['wrinkles'])} wrinkles, mean ripple along them "
              f"{row['mean_ripple_along_mm']:+.3f} mm; distance smooth {row['distance_smooth_mm']:.4f}"
              f" -> inferred {row['distance_inferred_mm']:.4f} mm{extra}; infer {row['infer_seconds']:.2f} s")
        if a.figures:
            from pathlib import Path

            from skinwrinkles.inference.figures import compression_figure
            Path(a.figures).mkdir(parents=True, exist_ok=True)
            compression_figure(Path(a.figures) / f"{name}_compression.png", UV, F,
                               res.vertex_compression[0], res.vertex_direction[0], res.wrinkles,
                               f"{name}: compression of the smooth motion, inferred wrinkles")
            compression_figure(Path(a.figures) / f"{name}_ripples.png", UV, F,
                               res.vertex_compression[0], res.vertex_direction[0], res.wrinkles,
                               f"{name}: filtered-away ripples, inferred wrinkles",
                               background=fh.r)
    if a.hand:
        h = hand_check()
        least = min(h["joints"], key=lambda j: j["least_stretch_across"])
        print(f"hand: {h['compressed_joints']} of {len(h['joints'])} hand-placed joint wrinkles "
              f"are compressed across by the fist or spread (least stretch across "
              f"{least['least_stretch_across']:.3f} at {least['name']}); infer found "
              f"{len(h['inferred'])} wrinkles in {h['infer_seconds']:.2f} s: " +
              ", ".join(f"{x['name']} {x['mean_distance_mm']:.1f} mm from {x['nearest_hand_placed']}"
                        for x in h["inferred"]))
        rows.append({"hand": h})
    if a.face:
        rows.append({"face": face_check(a.face, figures=a.figures)})
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
