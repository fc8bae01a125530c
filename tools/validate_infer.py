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

``--face ICT_FOLDER`` adds the kit's whole face (nose sneer, eye squint,
cheek squint, the mouth's smile and the scenes' smile preset) and what the
scan holds at the outer eye corners (:func:`canthus_check`); ``--hand`` the
whole hand (:func:`hand_check`: fist, extension, extension from the relaxed
hand, against the hand-placed joint wrinkles); ``--figures DIR`` writes the
compression maps with the inferred wrinkles (``infer_*.png``).

Run: ``PYTHONPATH=src .venv/bin/python tools/validate_infer.py [--hand] [--face
../shared/data/ict-facekit] [--figures docs/images] [--json out.json]``.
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


def _bez(C, t):
    t = t[:, None]
    C = np.asarray(C)
    return ((1 - t) ** 3) * C[0] + 3 * ((1 - t) ** 2) * t * C[1] + \
        3 * (1 - t) * t ** 2 * C[2] + t ** 3 * C[3]


def _on_surface(UV, F, V, uv):
    """3D points (k, 3) of UV points on a mesh with one UV per vertex."""
    from types import SimpleNamespace

    from skinwrinkles.inference.tracing import surface_points
    from skinwrinkles.texture.raster import rasterize
    tri, _ = rasterize(UV, F, 1024)
    return surface_points(SimpleNamespace(size=1024, tri=tri), uv, V, F, UV)


def _across_compression(Vref, Vrest, P, F, R_list, within: float = 3.0):
    """Shortening across hand-placed furrows: per triangle within ``within`` mm of them,
    1 - its least stretch over the poses, measured across the nearest furrow.

    The direction across a furrow (in each triangle's plane, perpendicular to the
    furrow's tangent at its nearest point) is taken on ``Vref`` (where the furrows
    lie) in the triangle's edge basis, and its stretch from ``Vrest`` to each pose
    of ``P`` is read in that basis: the shortening that would buckle the skin into
    that furrow, not a squeeze along it. Returns the triangles' centres (q, 3) and
    their shortenings (q,); None where no triangle is near.
    """
    Rall = np.concatenate(R_list)
    T = np.concatenate([np.gradient(R, axis=0) for R in R_list])
    X = Vref[F]
    C = X.mean(axis=1)
    d = np.linalg.norm(C[:, None] - Rall[None], axis=2)
    near = d.min(axis=1) < within
    if not near.any():
        return None
    k = np.argmin(d[near], axis=1)
    t = T[k] / np.maximum(np.linalg.norm(T[k], axis=1), 1e-12)[:, None]
    E0 = np.stack([X[near, 1] - X[near, 0], X[near, 2] - X[near, 0]], axis=2)     # (q, 3, 2)
    n = np.cross(E0[:, :, 0], E0[:, :, 1])
    a = np.cross(n, t)
    a /= np.maximum(np.linalg.norm(a, axis=1), 1e-12)[:, None]
    w = np.linalg.solve(np.einsum("qia,qib->qab", E0, E0), np.einsum("qia,qi->qa", E0, a)[..., None])[..., 0]

    def length(Y):
        Z = Y[F[near]]
        E = np.stack([Z[:, 1] - Z[:, 0], Z[:, 2] - Z[:, 0]], axis=2)
        return np.linalg.norm(np.einsum("qia,qa->qi", E, w), axis=1)
    L0 = length(Vrest)
    stretch = np.min([length(Pk) / np.maximum(L0, 1e-12) for Pk in P], axis=0)
    return C[near], 1.0 - stretch


def _across_compression_length(C, short, R_list, threshold: float,
                                within: float = 2.0) -> float:
    """How much of the furrows, mm, the poses shorten across by at least ``threshold``.

    ``C``, ``short``: :func:`_across_compression`'s per-triangle result (the
    triangles within 3 mm of the furrows). Each furrow point counts with its share
    of the furrow's length where a triangle within ``within`` mm of it is shortened
    across the furrow by at least ``threshold``. The largest shortening alone is one
    triangle's; a pose compresses a joint's furrows when this length reaches a
    wavelength (a wrinkle no longer than its own spacing is no crease)."""
    total = 0.0
    for R in R_list:
        seg = np.linalg.norm(np.diff(R, axis=0), axis=1)
        share = np.r_[seg, 0.0] * 0.5 + np.r_[0.0, seg] * 0.5     # each point's half segments
        d = np.linalg.norm(R[:, None] - C[None], axis=2)
        hit = np.array([bool((short[d[i] < within] >= threshold).any()) for i in range(len(R))])
        total += float(share[hit].sum())
    return total


def _alongside(Q: np.ndarray, R: np.ndarray, dense: int = 16) -> tuple[float, float, float]:
    """The part of an inferred polyline Q (k, 3) that runs alongside a furrow R (m, 3).

    A point of Q is alongside R where its nearest point on R (R resampled ``dense``
    times finer) is not one of R's two ends: past R's ends a longer crease goes on,
    it does not lie off R. Returns the mean distance of those points to R, mm, their
    length along Q, mm, and the angle, degrees, between their chord and the chord of
    the part of R they lie beside (inf, 0, 90 where fewer than two points are)."""
    t = np.linspace(0.0, len(R) - 1.0, dense * (len(R) - 1) + 1)
    i = np.minimum(t.astype(int), len(R) - 2)
    Rd = R[i] + (t - i)[:, None] * (R[i + 1] - R[i])
    d = np.linalg.norm(Q[:, None] - Rd[None], axis=2)
    k = np.argmin(d, axis=1)
    on = (k > 0) & (k < len(Rd) - 1)
    if on.sum() < 2:
        return float("inf"), 0.0, 90.0
    idx = np.flatnonzero(on)
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    length = float(seg[on[:-1] & on[1:]].sum())
    a = _chord(Q[idx])
    b = Rd[k[idx].max()] - Rd[k[idx].min()]
    b = b / max(np.linalg.norm(b), 1e-12)
    ang = float(np.degrees(np.arccos(min(abs(a @ b), 1.0))))
    return float(d[on, k[on]].mean()), length, ang


def _chord(P):
    d = P[-1] - P[0]
    return d / max(np.linalg.norm(d), 1e-12)


def hand_check(frames: int = 5, wavelength: float = 3.0, grid: int = 1024,
               figures: str | None = None, use_fold: bool = True, relaxed: float = 0.35,
               only: tuple | None = None, clusters: bool = False,
               mapping: str = "hand", follow_field: bool = False) -> dict:
    """The whole hand, palm included: fist, spread and extend against the joint wrinkles.

    ``mapping = "hand"`` (the default) infers on the bundled ``hand`` part in its
    own map, the hand scene's two charts (back, palm; the seam along the sides of
    the fingers), where the hand-placed wrinkles live. ``mapping = "atlas"`` takes
    the closed ``hand_arm`` mapped with an xatlas atlas (37 charts, split at their
    seams, as ``mapping.method = "atlas"`` maps a mesh file), whose seams cut some
    creases (the index finger's palmar end-joint crease and the thumb's cross three
    charts each; the tracing goes on across the seams). Each preset's frames from
    the rest to its extreme (t = 0 .. T / 2) are the poses, the rest the first.
    ``spread`` only spreads the fingers apart (about the palm normal). A fourth
    case, ``extend_from_relaxed``, takes the relaxed hand (the fist
    preset at ``relaxed`` of its strength: the fingers a little curled, as a
    hand at rest holds them) as the reference and the extension as the motion:
    the straightening shortens the back of the middle and end joints too, where
    the bundled hand's slack-skin wrinkles lie. Its wrinkles are compared on the
    straight hand (their texture points on its surface). ``only``: the cases
    to run (default all four).
    The hand-placed references, in 3D on the rest surface (the hand part shares
    the hand_arm's vertices): the 84 wrinkles of ``scenes/hand.toml`` (the joint
    clusters on the back, the flexion creases ``palm-...`` on the palm side, the
    palm's two transverse creases), each belonging to the joint its name gives
    (``[palm-]fingerN-K-...``: the head of bone fingerN-K; the transverse creases to
    none). ``clusters=True`` adds what
    :func:`~skinwrinkles.wrinkles.placement.finger_joint_clusters` places today
    (regenerated, not the scene's: 3 of its 50 run across the charts' seam of the
    hand's map, 100 mm and more over the hand, so they are off by default). Per
    inferred wrinkle: the mean distance of its points to the nearest hand-placed
    furrow and the angle between their chords; per joint (each finger bone's head),
    the nearest inferred wrinkle (the mean distance of its points to one of the
    joint's furrows, ``distance_mm``; and over its points beside the furrow,
    ``alongside_mm``, :func:`_alongside`), whether the pose compresses the skin
    within 3 mm of them, and how much of them it shortens across
    (``compressed_across_mm``; ``compresses``: a wavelength or more, the
    criterion's joints).
    The ripple-free criterion (a mesh with no scanned ripples): the skin under
    the wrinkle folds inward in the pose (``fold_of``: the rest's mean curvature
    minus the pose's, mean along the polyline, > 0) and the wrinkle runs across
    the finger (angle to the bone axis near 90 degrees). ``follow_field``: the
    inference's option of that name.
    """
    import dataclasses

    from skinwrinkles.inference.infer import fold_of
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.motion.animation import AnimationSpec, rig_of, sample
    from skinwrinkles.session import Session
    from skinwrinkles.texture.atlas import atlas_map
    from skinwrinkles.wrinkles.placement import finger_joint_clusters
    t0 = time.perf_counter()
    if mapping == "hand":        # the hand part's own two charts (palm, back), as split
        part = load_part("hand")
        V, FUV, UV = part.V, part.F, part.UV
        vo = np.arange(len(V))
        charts = 2
    else:
        part = load_part("hand_arm")
        V, F = part.V, part.F
        UV, FUV, rep = atlas_map(V, F, size=2048)
        vo = np.empty(len(UV), np.int64)
        vo[FUV.ravel()] = F.ravel()
        charts = int(rep.charts)
    atlas_s = time.perf_counter() - t0
    # hand-placed references in 3D
    hs = Session(load_scene("hand"), carve=False)
    ts = np.linspace(0.0, 1.0, 20)
    refs = {}
    for w in load_scene("hand").large.wrinkles:
        refs[("paper", w.name)] = _on_surface(hs.UV, hs.F, hs.V, _bez(w.control, ts))
    if clusters:   # the clusters of the part's own vertices (uv0, not the refined mesh's UVs)
        for w in finger_joint_clusters(load_part("hand"), hs.uv0):
            if not any(k[1] == w.name and np.allclose(R, _on_surface(
                    hs.UV, hs.F, hs.V, _bez(w.control, ts))) for k, R in refs.items()):
                refs[("cluster", w.name)] = _on_surface(hs.UV, hs.F, hs.V, _bez(w.control, ts))
    names = list(part.bone_names)
    joints = {}
    for n in names:
        if n.startswith("finger") and n.endswith(".L"):
            i = names.index(n)
            h = np.asarray(part.bone_heads[i], float)
            ax = np.asarray(part.bone_tails[i], float) - h
            joints[n] = (h, ax / np.linalg.norm(ax))
    # each hand-placed furrow belongs to the joint its name gives (``[palm-]fingerN-K-...``:
    # the head of bone fingerN-K, as tools/make_whole_hand.py places them); the palm's
    # transverse creases (palm-crease-...) belong to no finger joint
    import re
    owner = {}
    for k in refs:
        m = re.search(r"(finger\d-\d)-", k[1])
        if m and f"{m.group(1)}.L" in joints:
            owner[k] = f"{m.group(1)}.L"
    out = {"atlas_seconds": atlas_s, "charts": charts, "vertices": int(len(V)),
           "mapping": mapping,
           "reference_wrinkles": {"paper": sum(k[0] == "paper" for k in refs),
                                  "cluster": sum(k[0] == "cluster" for k in refs)}}
    def frames_of(preset, strength=1.0):
        spec = AnimationSpec(kind="skeleton", preset=preset, duration=2.0, strength=strength)
        rig = rig_of(spec, part, V)
        keys = rig.keyframes(spec)
        return np.stack([rig(sample(keys, float(t), "smoothstep"))
                         for t in np.linspace(0.0, 1.0, frames)])
    # the relaxed hand (fingers a little curled, as a hand at rest holds them): the
    # reference for the extension, which then straightens the fingers and bends them back
    relaxed = frames_of("fist", relaxed)[-1]
    cases = {"fist": (V, frames_of("fist")), "spread": (V, frames_of("spread")),
             "extend": (V, frames_of("extend")),
             "extend_from_relaxed": (relaxed, np.concatenate([relaxed[None],
                                                               frames_of("extend")]))}
    for preset, (Vr, P) in cases.items():
        if only and preset not in only:
            continue
        opts = InferOptions(wavelength=wavelength, grid=grid, min_length=2.0, smooth=0.5,
                            max_wrinkles=80, fold=use_fold, follow_field=follow_field)
        t0 = time.perf_counter()
        res = infer(Vr[vo], FUV, UV, P[:, vo], opts, rest_pose=0)
        secs = time.perf_counter() - t0
        kv = np.argmax(res.vertex_compression, axis=0)
        fold = fold_of(Vr[vo], FUV, P[:, vo], kv)
        from skinwrinkles.inference.tracing import surface_points
        from skinwrinkles.texture.raster import rasterize_attribute, sample_image
        fimg = rasterize_attribute(UV, FUV, fold, grid)
        found = []
        onV = {iw.name: surface_points(res.grid, iw.polyline_uv, V[vo], FUV, UV)
               for iw in res.wrinkles}     # on the straight hand, where the references lie
        for iw in res.wrinkles:
            Q = onV[iw.name]
            best = None
            for key, R in refs.items():
                d = float(np.min(np.linalg.norm(Q[:, None] - R[None], axis=2), axis=1).mean())
                if best is None or d < best[0]:
                    best = (d, key, R)
            ang = float(np.degrees(np.arccos(min(abs(_chord(Q) @ _chord(best[2])), 1.0))))
            mid = Q[len(Q) // 2]            # on the straight hand, as the joints are
            jn = min(joints, key=lambda n: np.linalg.norm(joints[n][0] - mid))
            h, ax = joints[jn]
            found.append({"name": iw.name, "length_mm": iw.record()["length_mm"],
                          "compression": iw.compression,
                          "nearest_hand_placed": f"{best[1][0]}:{best[1][1]}",
                          "mean_distance_mm": best[0], "angle_deg": ang,
                          "nearest_joint": jn, "joint_distance_mm": float(np.linalg.norm(mid - h)),
                          "angle_to_bone_deg": float(np.degrees(np.arccos(
                              min(abs(_chord(Q) @ ax), 1.0)))),
                          "fold_per_mm": float(np.nanmean(sample_image(fimg, iw.polyline_uv)))})
        # per joint: the hand-placed furrows at it, and the nearest inferred wrinkle
        per_joint = {}
        cmax = res.vertex_compression.max(axis=0)
        Vs = V[vo]
        for jn, (h, ax) in joints.items():
            R = [(k, Rj) for k, Rj in refs.items() if owner.get(k) == jn]
            if not R:
                continue
            Rall = np.concatenate([Rj for _, Rj in R])
            dv = np.min(np.linalg.norm(Vs[:, None] - Rall[None], axis=2), axis=1)
            comp = float(cmax[dv < 3.0].max()) if (dv < 3.0).any() else 0.0
            # the shortening across the joint's furrows, per triangle within 3 mm of them:
            # its largest, and how much of the furrows it reaches the threshold along
            got = _across_compression(Vs, Vr[vo], P[:, vo], FUV, [Rj for _, Rj in R])
            across = float(np.max(got[1])) if got is not None else 0.0
            clen = _across_compression_length(*got, [Rj for _, Rj in R], opts.threshold) \
                if got is not None else 0.0
            best = min(((float(np.min(np.linalg.norm(onV[iw.name][:, None] - Rj[None], axis=2),
                                      axis=1).mean()), iw.name, k[1]) for k, Rj in R
                        for iw in res.wrinkles), default=(float("inf"), None, None))
            # the nearest inferred crease alongside one of the joint's furrows (at least the
            # shortest wrinkle's length beside it, within 30 degrees of it: the tracing's
            # largest turn), its distance over the points beside the furrow
            side = min(((a[0], iw.name, k[1], a[1], a[2]) for k, Rj in R for iw in res.wrinkles
                        for a in [_alongside(onV[iw.name], Rj)]
                        if a[1] >= opts.min_length and a[2] <= 30.0),
                       default=(float("inf"), None, None, 0.0, 90.0))
            per_joint[jn] = {"hand_placed": len(R), "compression": comp,
                             "compressed": comp >= opts.threshold,
                             "compression_across": across,
                             "compressed_across": across >= opts.threshold,
                             "compressed_across_mm": clen,
                             "compresses": clen >= opts.wavelength,
                             "nearest_inferred": best[1], "distance_mm": best[0], "to": best[2],
                             "alongside_inferred": side[1], "alongside_mm": side[0],
                             "alongside_to": side[2], "alongside_length_mm": side[3],
                             "alongside_angle_deg": side[4]}
        at = sorted({x["nearest_joint"] for x in found})
        out[preset] = {"infer_seconds": secs, "seconds": res.seconds, "wrinkles": found,
                       "joints_with_inferred": at,
                       "joints": per_joint,
                       "joints_within_3mm": int(sum(v["distance_mm"] <= 3.0
                                                    for v in per_joint.values())),
                       "compressed_joints": int(sum(v["compressed"] for v in per_joint.values())),
                       "compressed_joints_within_3mm": int(sum(
                           v["compressed"] and v["distance_mm"] <= 3.0
                           for v in per_joint.values())),
                       "compressed_across_joints": int(sum(v["compressed_across"]
                                                           for v in per_joint.values())),
                       "compressed_across_joints_within_3mm": int(sum(
                           v["compressed_across"] and v["distance_mm"] <= 3.0
                           for v in per_joint.values())),
                       "compresses_joints": int(sum(v["compresses"] for v in per_joint.values())),
                       "compresses_joints_alongside_3mm": int(sum(
                           v["compresses"] and v["alongside_mm"] <= 3.0
                           for v in per_joint.values())),
                       "compresses_joints_within_3mm": int(sum(
                           v["compresses"] and v["distance_mm"] <= 3.0
                           for v in per_joint.values())),
                       "joints_with_reference": len(per_joint),
                       "mean_fold_along_per_mm": float(np.mean([x["fold_per_mm"] for x in found]))
                       if found else None,
                       "mean_fold_compressed_per_mm": float(np.nanmean(
                           np.where(res.grid.c > opts.threshold,
                                    rasterize_attribute(UV, FUV, fold, res.grid.size), np.nan)))}
        if figures:
            from pathlib import Path

            from skinwrinkles.inference.figures import compression_figure
            Path(figures).mkdir(parents=True, exist_ok=True)
            # the view of the side the pose compresses: the palm for the fist, the back
            # for the extension (the hand scene's planar axis looks at the back)
            toward = np.array([0.781, 0.587, 0.212]) * (-1.0 if preset == "fist" else 1.0)
            up = np.array([0.372, -0.71, 0.598])
            up = up - (up @ toward) / (toward @ toward) * toward
            axes = np.stack([np.cross(up, toward), up])
            side = "palm" if preset == "fist" else "back"
            h_up = V[vo] @ (up / np.linalg.norm(up))
            keep = h_up[FUV].min(axis=1) > h_up.max() - 170.0     # the hand, not the arm
            shown = [dataclasses.replace(iw, polyline=onV[iw.name]) for iw in res.wrinkles]
            # the spread's pictures also draw the hand-placed furrows (white, dashed) and
            # zoom on the knuckles, where it compresses
            ref = [R for k, R in refs.items() if k[0] == "paper"] if preset == "spread" else None
            compression_figure(Path(figures) / f"infer_hand_{preset}.png", UV, FUV[keep],
                               res.vertex_compression.max(axis=0),
                               res.vertex_direction[-1], shown,
                               f"hand {preset} ({side}): largest compression, inferred "
                               f"wrinkles" + (" (green), hand-placed (white)" if ref else ""),
                               V=V[vo], axes=axes, references=ref)
            if preset == "spread":
                compression_figure(Path(figures) / "infer_hand_spread_knuckles.png", UV,
                                   FUV[keep], res.vertex_compression.max(axis=0),
                                   res.vertex_direction[-1], shown,
                                   "hand spread (back), the knuckles: inferred (green), "
                                   "hand-placed (white)", V=V[vo], axes=axes,
                                   references=ref, window=(-15.0, 80.0, 150.0, 215.0))
        out[preset]["_res"] = res
        out[preset]["_onV"] = onV
    out["_refs"], out["_owner"], out["_joints"] = refs, owner, joints
    out["_V"], out["_UV"], out["_FUV"], out["_vo"] = V, UV, FUV, vo
    out["_cases"] = cases
    return out


def joint_figure(h: dict, preset: str, joint: str, path: str) -> None:
    """A picture of one joint: the compression there, the hand-placed and the inferred creases.

    Left, the skin on the side of the joint's nearest hand-placed furrow (within 22 mm
    along the bone and 14 mm across), seen from that side: the largest compression at
    the vertices, the joint's hand-placed furrows (black; the matched one thick; the
    other side's faint) and the inferred wrinkles (the nearest red, others orange).
    Right, the compression against the offset along the bone (0: the bone's head)
    within 5 mm of the finger's middle on that side, with the furrows' and the
    inferred wrinkles' mean offsets as lines. ``h``: what :func:`hand_check` returns.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    refs, owner, joints = h["_refs"], h["_owner"], h["_joints"]
    Vs = h["_V"][h["_vo"]]
    res, onV, J = h[preset]["_res"], h[preset]["_onV"], h[preset]["joints"]
    cmax = res.vertex_compression.max(axis=0)
    hd, ax = joints[joint]
    R = [(k, Rj) for k, Rj in refs.items() if owner.get(k) == joint]
    best = J[joint]["to"]
    Rb = next(Rj for k, Rj in R if k[1] == best) if best else R[0][1]
    n = Rb.mean(axis=0) - hd
    n -= (n @ ax) * ax
    n /= np.linalg.norm(n)
    lat = np.cross(ax, n)
    rel = Vs - hd
    sel = (np.abs(rel @ ax) < 22) & (np.abs(rel @ lat) < 14) & (rel @ n > 0)
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 6))
    # the colours span the joint's own compression (a spread's 0.1 reads as well as a fist's 0.7)
    sc = a.scatter(rel[sel] @ lat, rel[sel] @ ax, c=cmax[sel], s=6, cmap="viridis", vmin=0,
                   vmax=max(0.1, 1.25 * float(cmax[sel].max(initial=0.0))))
    plt.colorbar(sc, ax=a, label="largest compression")
    s2 = sel & (np.abs(rel @ lat) < 5)
    b.scatter(rel[s2] @ ax, cmax[s2], s=5, label="compression (within 5 mm of the middle)")
    for k, Rj in R:
        here = np.mean((Rj - hd) @ n) > 0
        a.plot((Rj - hd) @ lat, (Rj - hd) @ ax, "-k", lw=2 if k[1] == best else 1,
               alpha=1.0 if here else 0.25)
        if here:
            b.axvline(np.mean((Rj - hd) @ ax), color="k", lw=2 if k[1] == best else 1)
    for iw in res.wrinkles:
        Q = onV[iw.name] - hd
        m = (np.abs(Q @ ax) < 22) & (np.abs(Q @ lat) < 14) & (Q @ n > 0)
        if m.sum() < 2:
            continue
        near = iw.name == J[joint]["nearest_inferred"]
        a.plot(Q[m] @ lat, Q[m] @ ax, "-", color="red" if near else "orange", lw=2)
        a.text(*(Q[m][m.sum() // 2] @ np.stack([lat, ax], 1)), iw.name[8:], color="red",
               fontsize=7)
        m5 = m & (np.abs(Q @ lat) < 5)
        if m5.sum() >= 2:
            b.axvline(np.mean(Q[m5] @ ax), color="red", ls="--")
    a.plot([0], [0], "k+", ms=12)
    a.set_aspect("equal")
    a.set_xlabel("across the finger, mm")
    a.set_ylabel("along the bone (to its tail), mm")
    a.set_title(f"{preset} {joint}: {J[joint]['distance_mm']:.2f} mm from {best} "
                f"({J[joint]['nearest_inferred']}), compression {J[joint]['compression']:.2f}",
                fontsize=9)
    b.set_xlabel("along the bone, mm (0: the bone's head)")
    b.set_ylabel("compression")
    b.legend(fontsize=7)
    b.set_title("black: hand-placed (this side); red dashed: inferred", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def hand_robustness(grids=(768, 1024, 1536), atlas_grid: int = 1024,
                    follow_field: bool = False) -> dict:
    """The hand criterion per joint, fist and spread, at several grids and in the atlas map.

    Per case (``"hand 768"``, ..., ``"atlas 1024"``), preset and joint the pose
    shortens across its furrows (``compression_across`` at least the threshold, on
    one triangle or more): ``compressed_mm`` (how much of the joint's furrows it
    shortens across by at least the threshold), ``compresses`` (that reaches a
    wavelength), ``whole`` (the nearest inferred crease's mean distance over all its
    points, mm) and ``alongside`` (over its points beside the furrow), as
    :func:`hand_check` measures them.
    """
    out = {}
    cases = [("hand", g) for g in grids] + ([("atlas", atlas_grid)] if atlas_grid else [])
    for mapping, g in cases:
        h = hand_check(grid=g, mapping=mapping, only=("fist", "spread"),
                       follow_field=follow_field)
        out[f"{mapping} {g}"] = {p: {jn[:-2]: {"compressed_mm": v["compressed_across_mm"],
                                              "compresses": v["compresses"],
                                              "whole": v["distance_mm"],
                                              "alongside": v["alongside_mm"]}
                                     for jn, v in h[p]["joints"].items()
                                     if v["compressed_across"]}
                                 for p in ("fist", "spread")}
    return out


FACE_EXPRESSIONS = {
    "nose_sneer": ("noseSneer_L", "noseSneer_R"),
    "eye_squint": ("eyeSquint_L", "eyeSquint_R"),
    "cheek_squint": ("cheekSquint_L", "cheekSquint_R"),
    "mouth_smile": ("mouthSmile_L", "mouthSmile_R"),
    # the scenes' smile preset (motion/animation.py, ICT shapes): mouth, cheek and eye squint
    "smile": {"mouthSmile_L": 1.0, "mouthSmile_R": 1.0, "cheekSquint_L": 1.0,
              "cheekSquint_R": 1.0, "eyeSquint_L": 0.6, "eyeSquint_R": 0.6},
}


def _face_motion(z, names, n):
    """The summed offsets (n, 3), mm, of ICT shapes (a tuple: weight 1; a dict: weights)."""
    w = names if isinstance(names, dict) else {k: 1.0 for k in names}
    D = np.zeros((n, 3))
    for k, a in w.items():
        idx, d = z[f"{k}__idx"], z[f"{k}__delta"].astype(np.float64) * 10.0
        keep = idx < n
        D[idx[keep]] += a * d[keep]
    return D


def canthus_check(folder: str, names=("eye_squint", "cheek_squint", "smile"),
                  cutoffs=(30.0, 10.0, 5.0)) -> list:
    """Why no crow's feet: what the scan has at the outer eye corners, per cut-off.

    Around each lateral canthus (the outermost point of each eye hole; vertices
    3 to 25 mm from it, on its lateral side) the ripple (shape minus its
    low-passed self, along the normal) is summarised by its 5th and 95th
    percentiles, beside the smooth motion's largest compression there and the
    mesh's median edge length (the shortest wavelength it can carry is about
    twice that). Crow's feet, 2 to 4 mm apart, would show as troughs that survive
    a 5 to 10 mm cut-off.
    """
    import igl

    from skinwrinkles.inference.compression import (compression_from_metrics, to_vertices,
                                                    triangle_metrics)
    from skinwrinkles.mesh.ict import load_ict_full
    from skinwrinkles.texture.space import texture_map
    V, F, _, _ = load_ict_full(folder, shapes=(), face_only=True)
    z = np.load(f"{folder}/expressions.npz")
    UV = texture_map(V, F, return_space=True).uv
    eyes = [np.asarray(lp) for lp in igl.boundary_loop_all(F)
            if 20 < len(lp) < 200 and V[lp, 1].mean() > 0]
    corners = [int(lp[np.argmax(np.abs(V[lp, 0]))]) for lp in eyes]
    region = np.zeros(len(V), bool)
    for k in corners:
        d = np.linalg.norm(V - V[k], axis=1)
        region |= (d > 3.0) & (d < 25.0) & (np.abs(V[:, 0]) > np.abs(V[k, 0]) - 3.0)
    E = np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), 1), axis=0)
    edge = float(np.median(np.linalg.norm(V[E[region[E].all(1), 0]] - V[E[region[E].all(1), 1]],
                                          axis=1)))
    G0 = to_vertices(triangle_metrics(V, F, UV), V, F)
    rows = []
    for name in names:
        D = _face_motion(z, FACE_EXPRESSIONS[name], len(V))
        for cut in cutoffs:
            Ds = low_pass(V, F, D, cut)
            r = ripple_field(V, F, D, Ds)
            Gp = to_vertices(triangle_metrics(V + Ds, F, UV), V, F)
            c = compression_from_metrics(G0, Gp[None]).compression[0]
            rows.append({"expression": name, "cutoff_mm": cut, "edge_mm": edge,
                         "ripple_p5_mm": float(np.percentile(r[region], 5)),
                         "ripple_p95_mm": float(np.percentile(r[region], 95)),
                         "compression_max": float(c[region].max())})
            x = rows[-1]
            print(f"canthus {name} cut-off {cut:g} mm: ripple p5 {x['ripple_p5_mm']:+.3f} "
                  f"p95 {x['ripple_p95_mm']:+.3f} mm, smooth compression up to "
                  f"{x['compression_max']:.3f}; mesh edges {edge:.2f} mm")
    return rows


def face_check(folder: str, names=None, cutoff: float = 30.0, figures: str | None = None,
               follow_field: bool = False) -> list:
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
        D = _face_motion(z, FACE_EXPRESSIONS[name], len(V))
        fh = FH()
        fh.V, fh.F, fh.UV, fh.G, fh.D = V, F, UV, G, D
        fh.Ds = low_pass(V, F, D, cutoff)
        fh.r = ripple_field(V, F, D, fh.Ds)
        mask = (np.linalg.norm(D, axis=1) > 0.5) & ~border
        t0 = time.perf_counter()
        res = infer(V, F, UV, [V + fh.Ds], InferOptions(follow_field=follow_field))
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
               "midpoints_mm": [iw.polyline[len(iw.polyline) // 2].round(2).tolist()
                                for iw in res.wrinkles],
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
            compression_figure(Path(figures) / f"infer_face_{name}.png", UV, F,
                               res.vertex_compression[0], res.vertex_direction[0], res.wrinkles,
                               f"face {name}: compression of the smooth motion, inferred "
                               f"wrinkles", V=V)
            compression_figure(Path(figures) / f"infer_face_{name}_ripples.png", UV, F,
                               res.vertex_compression[0], res.vertex_direction[0], res.wrinkles,
                               f"face {name}: filtered-away ripples, inferred wrinkles",
                               background=fh.r, V=V)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--figures", help="folder for the compression maps")
    ap.add_argument("--only", nargs="*", help="expressions (default all)")
    ap.add_argument("--hand", action="store_true", help="also the hand's joint wrinkles")
    ap.add_argument("--joint-figures", metavar="DIR", help="with --hand: a picture of each "
                    "joint the fist or spread compresses with no inferred crease within 3 mm")
    ap.add_argument("--hand-mapping", default="hand", choices=("hand", "atlas"),
                    help="the hand part's own two charts (default) or hand_arm's atlas")
    ap.add_argument("--hand-robustness", action="store_true", help="the hand criterion per "
                    "joint at grids 768, 1024, 1536 and in the atlas map (a table)")
    ap.add_argument("--follow-field", action="store_true", help="infer with "
                    "follow_field = true (curves keep to the field where no ridge is in reach)")
    ap.add_argument("--face", metavar="ICT_FOLDER", help="also other expressions on the whole "
                    "face (the kit's folder, e.g. ../shared/data/ict-facekit)")
    a = ap.parse_args(argv)
    o = ForeheadOptions()
    V, F, shapes, _ = load_ict("forehead")
    sc = load_scene("forehead")
    from skinwrinkles.experiments.forehead import forehead_uv
    UV = forehead_uv(V, F)
    G = vertex_metric(V, F, UV)
    opts = InferOptions(follow_field=a.follow_field)
    rows = []
    if a.hand_robustness:
        r = hand_robustness(follow_field=a.follow_field)
        print("per joint: the nearest inferred crease's mean distance, mm, over all its "
              "points / over those beside the furrow; * the pose shortens across less than "
              "a wavelength of the joint's furrows (not a joint it compresses)")
        for preset in ("fist", "spread"):
            joints = sorted({j for x in r.values() for j in x[preset]})
            print(f"{preset:10s} " + " ".join(f"{j:>11s}" for j in joints)
                  + "  within 3 mm (whole, alongside)")
            for case, x in r.items():
                d = x[preset]
                cells = [f"{d[j]['whole']:5.2f}/{d[j]['alongside']:4.2f}"
                         + (" " if d[j]["compresses"] else "*") if j in d else f"{'-':>11s}"
                         for j in joints]
                on = [v for v in d.values() if v["compresses"]]
                print(f"{case:>10s} " + " ".join(f"{c:>11s}" for c in cells)
                      + f"  {sum(v['whole'] <= 3.0 for v in on)}/{len(on)}, "
                        f"{sum(v['alongside'] <= 3.0 for v in on)}/{len(on)}")
        rows.append({"hand_robustness": r})
        if not (a.hand or a.face or a.only):
            if a.json:
                with open(a.json, "w") as f:
                    json.dump(rows, f, indent=1)
            return 0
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
            compression_figure(Path(a.figures) / f"infer_forehead_{name}.png", UV, F,
                               res.vertex_compression[0], res.vertex_direction[0], res.wrinkles,
                               f"{name}: compression of the smooth motion, inferred wrinkles")
            compression_figure(Path(a.figures) / f"infer_forehead_{name}_ripples.png", UV, F,
                               res.vertex_compression[0], res.vertex_direction[0], res.wrinkles,
                               f"{name}: filtered-away ripples, inferred wrinkles",
                               background=fh.r)
    if a.hand:
        h = hand_check(figures=a.figures, mapping=a.hand_mapping, follow_field=a.follow_field)
        if a.joint_figures:     # a picture of each compressed joint without a crease near
            from pathlib import Path
            Path(a.joint_figures).mkdir(parents=True, exist_ok=True)
            for preset in ("fist", "spread"):
                for jn, v in h[preset]["joints"].items():
                    if (v["compressed"] or v["compressed_across"]) and v["distance_mm"] > 3.0:
                        joint_figure(h, preset, jn, str(Path(a.joint_figures) /
                                                        f"joint_{preset}_{jn[:-2]}.png"))
        for k in [k for k in h if k.startswith("_")]:      # arrays, for callers only
            h.pop(k)
        for preset in ("fist", "spread", "extend", "extend_from_relaxed"):
            x = h[preset]
            x.pop("_res"), x.pop("_onV")
            w = x["wrinkles"]
            near = [v["mean_distance_mm"] for v in w]
            print(f"hand {preset}: {len(w)} wrinkles in {x['infer_seconds']:.2f} s "
                  f"({h['vertices']} vertices, {h['charts']} charts); "
                  f"{sum(d <= 3.0 for d in near)} within 3 mm of a hand-placed one "
                  f"(median {np.median(near) if near else float('nan'):.1f} mm, angle median "
                  f"{np.median([v['angle_deg'] for v in w]) if w else float('nan'):.0f} deg); "
                  f"joints with hand-placed furrows {x['joints_with_reference']}, "
                  f"{x['joints_within_3mm']} with an inferred wrinkle within 3 mm "
                  f"({x['compressed_joints_within_3mm']} of the {x['compressed_joints']} "
                  f"that the pose compresses there; "
                  f"{x['compressed_across_joints_within_3mm']} of the "
                  f"{x['compressed_across_joints']} it shortens across their furrows; "
                  f"the criterion: {x['compresses_joints_alongside_3mm']} of the "
                  f"{x['compresses_joints']} whose furrows it shortens across over a "
                  f"wavelength or more have one beside them, {x['compresses_joints_within_3mm']} "
                  f"by the whole crease's mean); angle to the bone median "
                  f"{np.median([v['angle_to_bone_deg'] for v in w]) if w else float('nan'):.0f} deg; "
                  f"wrinkles at {len(x['joints_with_inferred'])} joints "
                  f"({', '.join(j[6:-2] for j in x['joints_with_inferred'])}); "
                  f"fold along {x['mean_fold_along_per_mm'] or float('nan'):+.4f} /mm vs "
                  f"{x['mean_fold_compressed_per_mm']:+.4f} /mm over the compressed skin")
        rows.append({"hand": h})
    if a.face:
        rows.append({"face": face_check(a.face, figures=a.figures, follow_field=a.follow_field)})
        rows.append({"canthus": canthus_check(a.face)})
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
