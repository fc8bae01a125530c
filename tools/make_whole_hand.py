"""Build the bundled whole left hand (``hand.npz``) from the bundled ``hand_arm.npz``.

::

    .venv/bin/python tools/make_whole_hand.py            # writes src/.../makehuman/hand.npz
    .venv/bin/python tools/make_whole_hand.py --fields   # prints hand.toml's [[field]] tables
    .venv/bin/python tools/make_whole_hand.py --scene hand       # rewrites its fields, wrinkles
    .venv/bin/python tools/make_whole_hand.py --picture uv.png   # the UV layout

Deterministic (no random choice; the npz is written with fixed zip dates, so a
rerun leaves git clean). What it does:

1. **Cut at the wrist.** ``hand_arm`` (the closed left hand and forearm) is cut
   by a plane across the forearm, perpendicular to the ``lowerarm02`` bone,
   just below the strip the hand shares with the bundled ``forearm`` part
   (``forearm``'s group ``shared_hand``, kept whole so that the multi-part
   scenes still find it): the triangles with all three corners above the plane
   are kept. The result is a disk: the whole hand, all five fingers and the
   thumb intact, with one boundary loop at the wrist. ``meta["wrist_plane"]`` is
   the least-squares plane of that loop (point, unit normal towards the fingers).
2. **Two charts, like a glove pattern.** Every triangle is *dorsal* (back of the
   hand, dorsal fingers) or *palmar* (palm, ventral fingers) by the sign of its
   normal against the skin-weighted dorsal direction of its bones: the back of
   the hand's normal ``nd`` (the dorsal part's plane normal), made
   perpendicular to each finger bone, and for the thumb the flatter axis of its
   cross-section signed towards ``nd``. Three majority passes over the edge
   neighbours smooth the seam; stray islands go to the other chart until each
   chart is one disk. The seam runs along the sides of the fingers and the
   thumb and splits the wrist loop in two.
3. **Flattened fold-free.** Each chart is flattened by libigl's LSCM (two
   boundary vertices fixed far apart), scaled to its 3D area, turned so the
   middle finger points to +v (the palmar chart seen from the palm, so it is
   the dorsal one mirrored), and the two are packed side by side into the unit
   square at one scale (the same mm per texel on both), dorsal on the left,
   with a margin of 0.02.
4. **Split at the seam.** A vertex on the seam gets one copy per chart (each
   with its chart's UV, the same position, weights and base id);
   ``weld`` gives each vertex its vertex of the welded surface (the wrinkle
   pipeline welds the seam back: direction fields on the welded surface,
   displaced positions and normals averaged on the copies).

Groups: ``dorsal`` and ``palmar`` (the vertices of each chart), ``seam`` (the
copies on the seam), ``shared_forearm`` (the strip shared with ``forearm``, its
dorsal copies), ``wrist`` (the boundary loop).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / "src" / "skinwrinkles" / "data" / "makehuman"
#: the back of the hand's normal (``hand_dorsal``'s ``meta["plane_normal"]``)
ND = np.array([0.7898535316023296, 0.6073986002580574, 0.08484302575863699])
#: the texture-space margin around and between the two charts
MARGIN = 0.02
DORSAL, PALMAR = 1, 0


def _load(name: str) -> dict:
    with np.load(DATA / f"{name}.npz") as z:
        return {k: z[k] for k in z.files}


def _tool(name: str):
    """A sibling script of tools/ as a module (``place_wrinkles``, ``extract_makehuman``)."""
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _save_npz(path: Path, arrays: dict) -> None:
    """``np.savez_compressed``, byte-identical from run to run (the extraction's writer)."""
    _tool("extract_makehuman")._save_npz(path, arrays)


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


# ----------------------------------------------------------------------------- 1. the cut

def cut_at_wrist(arm: dict, forearm: dict):
    """(kept vertex ids of hand_arm, F on them, the cut's axis, offset, quad of each triangle)."""
    import igl
    V = arm["V"].astype(np.float64)
    F = arm["F"].astype(np.int64)
    names = [str(b) for b in arm["bone_names"]]
    i = names.index("lowerarm02.L")
    axis = _unit(arm["bone_tails"][i].astype(float) - arm["bone_heads"][i])
    strip = set(forearm["base_ids"][forearm["group/shared_hand"]].tolist())
    in_strip = np.isin(arm["base_ids"], list(strip))
    c = float((V[in_strip] @ axis).min()) - 0.01        # just below the shared strip
    keep = V @ axis >= c
    Fk = F[keep[F].all(axis=1)]
    used, inv = np.unique(Fk, return_inverse=True)
    Fc = inv.reshape(Fk.shape).astype(np.int64)
    loops = igl.boundary_loop_all(Fc)
    if len(loops) != 1:
        raise SystemExit(f"the wrist cut has {len(loops)} boundary loops, not one")
    # each quad of MakeHuman's mesh was split (a, b, c), (a, c, d) into rows 2k, 2k + 1
    rows = np.arange(len(F))
    pair = np.zeros(len(F), dtype=bool)
    even = (F[0::2, 0] == F[1::2, 0]) & (F[0::2, 2] == F[1::2, 1])
    pair[0::2], pair[1::2] = even, even
    quad = np.where(pair, rows // 2, len(F) + rows)[keep[F].all(axis=1)]
    return used, Fc, axis, c, np.unique(quad, return_inverse=True)[1].reshape(-1)


# ----------------------------------------------------------------------------- 2. the charts

def dorsal_directions(arm: dict) -> np.ndarray:
    """(k, 3): each bone's dorsal direction (perpendicular to a finger bone's axis)."""
    V = arm["V"].astype(np.float64)
    W = arm["weights"].astype(np.float64)
    H = arm["bone_heads"].astype(np.float64)
    T = arm["bone_tails"].astype(np.float64)
    names = [str(b) for b in arm["bone_names"]]
    # the thumb: the flatter axis of the cross-section of its two outer bones
    t2, t3 = names.index("finger1-2.L"), names.index("finger1-3.L")
    m = (W[:, t2] > 0.5) | (W[:, t3] > 0.5)
    a = _unit(T[t3] - H[t2])
    X = V[m] - V[m].mean(axis=0)
    X -= np.outer(X @ a, a)
    minor = np.linalg.svd(X, full_matrices=False)[2][1]
    thumb = minor * np.sign(minor @ ND)
    D = np.zeros((len(names), 3))
    for i, n in enumerate(names):
        d = thumb if n.startswith("finger1") else ND
        if n.startswith("finger"):
            a = _unit(T[i] - H[i])
            d = d - (d @ a) * a
        D[i] = _unit(d)
    return D


def _components(F: np.ndarray, faces: np.ndarray) -> list[np.ndarray]:
    """Edge-connected components of the triangles ``faces`` of F, largest first."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    import igl
    if len(faces) == 0:
        return []
    sub = F[faces]
    TT, _ = igl.triangle_triangle_adjacency(sub)
    r, c = np.nonzero(TT >= 0)
    A = coo_matrix((np.ones(len(r)), (r, TT[r, c])), shape=(len(sub), len(sub)))
    k, lab = connected_components(A, directed=False)
    comps = [faces[lab == j] for j in range(k)]
    return sorted(comps, key=lambda x: (-len(x), int(x.min())))


def _is_disk(F: np.ndarray) -> bool:
    import igl
    used, inv = np.unique(F, return_inverse=True)
    Fc = inv.reshape(F.shape)
    E = np.sort(np.concatenate([Fc[:, [0, 1]], Fc[:, [1, 2]], Fc[:, [2, 0]]]), axis=1)
    ne = len(np.unique(E, axis=0))
    chi = len(used) - ne + len(Fc)
    loops = igl.boundary_loop_all(Fc)
    nonmanifold = len(igl.boundary_loop_all(Fc)) != 1 or \
        sum(len(l) for l in loops) != len(np.unique(np.concatenate(loops)))
    return chi == 1 and len(loops) == 1 and not nonmanifold


def label_charts(V: np.ndarray, F: np.ndarray, W: np.ndarray, D: np.ndarray,
                 quad: np.ndarray) -> np.ndarray:
    """(m,) 1 for dorsal triangles, 0 for palmar: two disks."""
    import igl
    from scipy.sparse import coo_matrix
    N = igl.per_face_normals(V, F, np.array([0.0, 0.0, 1.0]))
    A = igl.doublearea(V, F)
    Dv = W @ D
    score = np.einsum("ij,ij->i", N, Dv[F].mean(axis=1)) * A
    nq = int(quad.max()) + 1
    qlab = (np.bincount(quad, score, minlength=nq) > 0).astype(np.int64)
    # quads' neighbours (across any edge of their triangles)
    TT, _ = igl.triangle_triangle_adjacency(F)
    r, c = np.nonzero(TT >= 0)
    qa, qb = quad[r], quad[TT[r, c]]
    k = qa != qb
    Q = coo_matrix((np.ones(int(k.sum())), (qa[k], qb[k])), shape=(nq, nq)).tocsr()
    Q.data[:] = 1.0
    deg = np.asarray(Q.sum(axis=1)).ravel()
    for _ in range(4):
        ones = Q @ qlab
        qlab = np.where(ones > 0.6 * deg, 1, np.where(deg - ones > 0.6 * deg, 0, qlab))
    lab = qlab[quad]
    for _ in range(20):                     # stray islands to the other chart
        changed = False
        for side in (DORSAL, PALMAR):
            comps = _components(F, np.flatnonzero(lab == side))
            for extra in comps[1:]:
                lab[extra] = 1 - side
                changed = True
        # bow-tie vertices (a chart touching itself at a corner): its lone wedge flips
        for side in (DORSAL, PALMAR):
            sub = np.flatnonzero(lab == side)
            if not _is_disk(F[sub]):
                used, inv = np.unique(F[sub], return_inverse=True)
                loops = igl.boundary_loop_all(inv.reshape(-1, 3))
                flat = np.concatenate(loops)
                vals, cnt = np.unique(flat, return_counts=True)
                for v in used[vals[cnt > 1]]:
                    faces = np.flatnonzero((F == v).any(axis=1) & (lab == side))
                    lab[faces[1:]] = 1 - side        # deterministic: keep the first wedge
                    changed = True
                # holes: the other side's islands enclosed (more than one loop)
                if len(loops) > 1:
                    other = _components(F, np.flatnonzero(lab != side))
                    for extra in other[1:]:
                        lab[extra] = side
                        changed = True
        if not changed:
            break
    for side in (DORSAL, PALMAR):
        if not _is_disk(F[lab == side]):
            raise SystemExit(f"chart {side} is not a disk")
    return lab


# ----------------------------------------------------------------------------- 3. flattening

def flatten(V: np.ndarray, F: np.ndarray, iterations: int = 60) -> np.ndarray:
    """A fold-free flattening of a disk (V, F on its own vertices), counter-clockwise.

    Tutte's embedding (uniform weights, the boundary on a circle by arc length:
    one-to-one), then SLIM iterations of the symmetric Dirichlet energy with the
    boundary free (libigl; no step flips a triangle, and the iterations stop
    before the boundary would cross itself), so the chart's triangles keep their
    3D shapes and sizes as far as a flat map can.
    """
    import igl
    from scipy.sparse import coo_matrix, diags
    from scipy.sparse.linalg import spsolve
    n = len(V)
    loop = igl.boundary_loop(F)
    seg = np.linalg.norm(V[loop] - V[np.roll(loop, -1)], axis=1)
    t = np.r_[0.0, np.cumsum(seg)[:-1]] / seg.sum() * 2 * np.pi
    R = np.sqrt(igl.doublearea(V, F).sum() / 2 / np.pi)
    bc = R * np.c_[np.cos(t), np.sin(t)]
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    A = coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    A = ((A + A.T) > 0).astype(np.float64)
    L = diags(np.asarray(A.sum(axis=1)).ravel()) - A
    free = np.setdiff1d(np.arange(n), loop)
    UV = np.zeros((n, 2))
    UV[loop] = bc
    L = L.tocsr()
    rhs = -L[free][:, loop] @ bc
    UV[free] = np.column_stack([spsolve(L[free][:, free].tocsc(), rhs[:, d]) for d in range(2)])
    if (signed_areas(UV, F) <= 0).any():
        UV[:, 0] *= -1
    data = igl.slim_precompute(np.asfortranarray(V), np.asfortranarray(F.astype(np.int32)),
                               np.asfortranarray(UV), igl.MappingEnergyType.SYMMETRIC_DIRICHLET,
                               np.zeros(0, np.int32), np.zeros((0, 2), order="F"), 0.0)
    from skinwrinkles.texture.quality import mapping_report
    good = UV
    for _ in range(iterations // 5):     # stop before the boundary would cross itself
        UV = np.array(igl.slim_solve(data, 5), dtype=np.float64)[:, :2]
        if not mapping_report(V, F, UV)["one_to_one"]:
            break
        good = UV
    UV = good
    if signed_areas(UV, F).sum() < 0:
        UV[:, 0] *= -1
    return UV


def signed_areas(UV: np.ndarray, F: np.ndarray) -> np.ndarray:
    e1, e2 = UV[F[:, 1]] - UV[F[:, 0]], UV[F[:, 2]] - UV[F[:, 0]]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def _rotate(UV: np.ndarray, ang: float) -> np.ndarray:
    c, s = np.cos(ang), np.sin(ang)
    return UV @ np.array([[c, s], [-s, c]])


def _turn(UV: np.ndarray, frm: np.ndarray, to: np.ndarray) -> np.ndarray:
    """Rotate UV so that the direction frm -> to points to +v."""
    d = to - frm
    ang = np.pi / 2 - np.arctan2(d[1], d[0])
    c, s = np.cos(ang), np.sin(ang)
    return UV @ np.array([[c, s], [-s, c]])


# ----------------------------------------------------------------------------- 4. packing

#: raster cell of the packing search, mm; gap kept between the charts, cells
CELL, GAP = 1.5, 3


def _raster(UV: np.ndarray, F: np.ndarray, shape) -> np.ndarray:
    from PIL import Image, ImageDraw
    img = Image.new("1", (shape[1], shape[0]), 0)
    d = ImageDraw.Draw(img)
    for tri in UV[F] / CELL:
        d.polygon([tuple(p) for p in tri], fill=1, outline=1)
    return np.asarray(img, dtype=np.float64)


def pack_two(A: np.ndarray, B: np.ndarray, FA: np.ndarray, FB: np.ndarray):
    """Two charts (mm) in the unit square at one scale: (their UVs, the scale, the turns).

    Chart A is turned by -30 to 30 degrees (steps of 5) from fingers up, chart B
    by the same from fingers down; for every pair the placements of B that keep
    ``GAP`` raster cells from A are found at once by an FFT correlation of the
    two rasters (``CELL`` mm cells), and the placement with the smallest square
    around both wins (ties: the first). Deterministic.
    """
    from scipy.ndimage import binary_dilation
    from scipy.signal import fftconvolve
    best = None
    angles = np.arange(-30.0, 30.1, 5.0)
    for a0 in angles:
        ua = _rotate(A, np.radians(a0))
        ua = ua - ua.min(axis=0)
        ha = np.ceil(ua.max(axis=0) / CELL).astype(int) + 2
        ra = binary_dilation(_raster(ua, FA, (ha[1], ha[0])), iterations=GAP).astype(float)
        for a1 in angles:
            ub = _rotate(B, np.radians(180.0 + a1))
            ub = ub - ub.min(axis=0)
            hb = np.ceil(ub.max(axis=0) / CELL).astype(int) + 2
            rb = _raster(ub, FB, (hb[1], hb[0]))
            C = fftconvolve(ra, rb[::-1, ::-1], mode="full")
            ok = C < 0.5
            di = np.arange(C.shape[0])[:, None] - (rb.shape[0] - 1)   # rows (v)
            dj = np.arange(C.shape[1])[None, :] - (rb.shape[1] - 1)   # columns (u)
            h = np.maximum(ra.shape[0], di + rb.shape[0]) - np.minimum(0, di)
            w = np.maximum(ra.shape[1], dj + rb.shape[1]) - np.minimum(0, dj)
            side = np.where(ok, np.maximum(h, w), np.iinfo(np.int64).max)
            k = int(np.argmin(side))
            i, j = np.unravel_index(k, side.shape)
            if best is None or side[i, j] < best[0]:
                best = (int(side[i, j]), ua, ub + np.array([dj[0, j], di[i, 0]]) * CELL,
                        float(a0), float(180.0 + a1))
    _, ua, ub, t0, t1 = best
    lo = np.minimum(ua.min(axis=0), ub.min(axis=0))
    hi = np.maximum(ua.max(axis=0), ub.max(axis=0))
    scale = (1.0 - 2 * MARGIN) / float((hi - lo).max())
    off = (1.0 - (hi - lo) * scale) / 2
    return [(ua - lo) * scale + off, (ub - lo) * scale + off], scale, [t0, t1]


# ----------------------------------------------------------------------------- the part

def build() -> tuple[dict, dict]:
    """(the npz arrays, a report)."""
    arm, forearm = _load("hand_arm"), _load("forearm")
    used, Fw, axis, c, quad = cut_at_wrist(arm, forearm)
    Vw = arm["V"].astype(np.float64)[used]
    Ww = arm["weights"].astype(np.float64)[used]
    Ww /= Ww.sum(axis=1, keepdims=True)
    base = arm["base_ids"].astype(np.int64)[used]
    names = [str(b) for b in arm["bone_names"]]
    lab = label_charts(Vw, Fw, Ww, dorsal_directions(arm), quad)
    tip = np.asarray(arm["bone_tails"][names.index("finger3-3.L")], dtype=np.float64)
    charts = []
    for side in (DORSAL, PALMAR):
        faces = np.flatnonzero(lab == side)
        cv, inv = np.unique(Fw[faces], return_inverse=True)
        Fc = inv.reshape(-1, 3).astype(np.int64)
        UV = flatten(Vw[cv], Fc)
        p = Vw[cv] @ axis
        low = UV[p <= p.min() + 8.0].mean(axis=0)                     # the wrist end
        hi = UV[int(np.argmin(np.linalg.norm(Vw[cv] - tip, axis=1)))]   # the middle fingertip
        UV = _turn(UV, low, hi)
        charts.append((faces, cv, Fc, UV))
    # pack: one scale (the same mm per texel on both charts), the palmar chart turned
    # upside down so that the two hands' fingers interlock (pack_two)
    placed, scale, turns = pack_two(charts[0][3], charts[1][3], charts[0][2], charts[1][2])
    V_out, UV_out, weld, W_out, B_out, F_out, side_of = [], [], [], [], [], [], []
    n0 = 0
    for (faces, cv, Fc, _), uv, side in zip(charts, placed, (DORSAL, PALMAR)):
        V_out.append(Vw[cv])
        UV_out.append(uv)
        weld.append(cv)
        W_out.append(Ww[cv])
        B_out.append(base[cv])
        F_out.append((faces, Fc + n0))
        side_of.append(np.full(len(cv), side))
        n0 += len(cv)
    V = np.concatenate(V_out)
    UV = np.concatenate(UV_out)
    weld = np.concatenate(weld)
    F = np.zeros_like(Fw)
    for faces, Fc in F_out:
        F[faces] = Fc                                  # the triangles keep hand_arm's order
    side = np.concatenate(side_of)
    W = np.concatenate(W_out)
    B = np.concatenate(B_out)
    # groups
    import igl
    cnt = np.bincount(weld, minlength=len(Vw))
    seam = np.flatnonzero(cnt[weld] > 1)
    wl = igl.boundary_loop_all(Fw)[0]
    wrist = np.flatnonzero(np.isin(weld, wl))
    strip_base = forearm["base_ids"][forearm["group/shared_hand"]]
    shared = np.flatnonzero(np.isin(B, strip_base) & (side == DORSAL))
    # the wrist plane: the least-squares plane of the boundary loop
    P = Vw[wl]
    pc = P.mean(axis=0)
    nrm = np.linalg.svd(P - pc, full_matrices=False)[2][2]
    nrm *= np.sign(nrm @ axis)
    sa = signed_areas(UV, F)
    flipped = int((sa <= 0).sum())
    meta = {
        "plane_normal": ND.tolist(),
        "wrist_plane": {"point": [round(float(x), 4) for x in pc],
                        "normal": [round(float(x), 6) for x in nrm]},
        "mm_per_uv": round(1.0 / scale, 4),
        "chart_turns_deg": turns,
        "made_by": "tools/make_whole_hand.py from hand_arm.npz",
    }
    arrays = {
        "V": V.astype(np.float32), "F": F.astype(np.int32), "UV": UV.astype(np.float32),
        "weld": weld.astype(np.int32), "base_ids": B.astype(np.int32),
        "weights": W.astype(np.float32),
        "bone_heads": arm["bone_heads"], "bone_tails": arm["bone_tails"],
        "bone_names": arm["bone_names"], "bone_parents": arm["bone_parents"],
        "bone_rolls": arm["bone_rolls"],
        "description": np.array("the whole left hand, all five fingers and the thumb, cut at "
                                "the wrist (open disk); two UV charts, dorsal and palmar, "
                                "split at the seam (weld)"),
        "meta_json": np.array(json.dumps(meta, sort_keys=True)),
        "group/dorsal": np.flatnonzero(side == DORSAL).astype(np.int32),
        "group/palmar": np.flatnonzero(side == PALMAR).astype(np.int32),
        "group/seam": seam.astype(np.int32),
        "group/wrist": wrist.astype(np.int32),
        "group/shared_forearm": shared.astype(np.int32),
    }
    bl = np.linalg.norm(P - np.roll(P, -1, axis=0), axis=1).sum()
    report = {"vertices": len(V), "welded vertices": len(Vw), "triangles": len(F),
              "dorsal triangles": int((lab == DORSAL).sum()),
              "palmar triangles": int((lab == PALMAR).sum()), "seam copies": len(seam),
              "flipped or zero-area UV triangles": flipped,
              "wrist loop": f"{len(wl)} vertices, {bl:.1f} mm, within "
                            f"{np.abs((P - pc) @ nrm).max():.2f} mm of its plane",
              "mm per unit of uv": round(1.0 / scale, 2),
              "shared_forearm": f"{len(shared)} of {len(strip_base)}"}
    return arrays, report


def field_tables(part=None, boost: float = 0.0) -> str:
    """hand.toml's two [[field]] tables, placed from the skeleton (printed by ``--fields``).

    Vectors at the joints of every finger bone and the middle of the others, on
    the back and on the palm (the surface vertex farthest out along the bone's dorsal direction, or
    against it): across the bone, turned by +-angle towards it, angles and
    magnitudes by region (the paper's Figure 4: the families cross at about 60
    degrees on the back of the hand, 30 at the finger joints, where the
    magnitude is larger). The 3D direction becomes the vertex's texture-space
    angle through its triangle's Jacobian. ``boost`` is added to every magnitude
    (the aged hand's 0.15).
    """
    from skinwrinkles.fields.direction_field import uv_jacobians
    from skinwrinkles.mesh.parts import load_part
    part = part or load_part("hand")
    V, F, UV, W = part.V, part.F, part.UV, part.weights
    names = part.bone_names
    arm = _load("hand_arm")
    D = dorsal_directions(arm)
    J = uv_jacobians(V, F, UV)
    import igl
    N = igl.per_vertex_normals(V, F)
    seam = set(part.groups["seam"].tolist())
    # (bone, t along it, angle, magnitude, label)
    spots = []
    for i, n in enumerate(names):
        if n.startswith("finger"):
            spots += [(i, 0.0, 15.0, 0.7, f"{n} joint")]
        elif n.startswith("metacarpal"):
            spots += [(i, 0.5, 30.0, 0.4, f"{n} back")]
        elif n.startswith("wrist"):
            spots += [(i, 0.5, 15.0, 0.3, "wrist")]
        elif n == "lowerarm02.L":
            spots += [(i, 0.9, 15.0, 0.3, "forearm")]
    tables = {+1: [], -1: []}
    used = set()
    for i, t, ang, mag, label in spots:
        h, tl = part.bone_heads[i], part.bone_tails[i]
        a = _unit(tl - h)
        p = h + t * (tl - h)
        near = np.flatnonzero((np.abs((V - p) @ a) < 3.0) & (W[:, i] > 0.3))
        if names[i] == "lowerarm02.L" or names[i] == "wrist.L":
            near = np.flatnonzero(np.abs((V - p) @ a) < 4.0)
        near = np.array([v for v in near if v not in seam], dtype=np.int64)
        if len(near) == 0:
            continue
        d = D[i] - (D[i] @ a) * a
        for where, sgn in (("back", 1), ("palm", -1)):
            v = int(near[np.argmax(sgn * ((V[near] - p) @ d))])
            if v in used:
                continue
            used.add(v)
            n_ = N[v]
            across = _unit(np.cross(n_, a))
            along = _unit(a - (a @ n_) * n_)
            for fam in (+1, -1):
                r = np.radians(ang)
                t3 = np.cos(r) * across + fam * np.sin(r) * along
                # the texture-space direction d with J d = t3 (least squares)
                Jv = J[v]                      # (3, 2): texture space to surface
                duv = np.linalg.lstsq(Jv, t3, rcond=None)[0]
                deg = float(np.degrees(np.arctan2(duv[1], duv[0])))
                pt = [round(float(x), 2) for x in V[v]]
                m = min(1.0, mag * (0.8 if where == "palm" else 1.0) + boost)
                tables[fam].append(f"[[field.vectors]]  # {label}, {where}\n"
                                   f"near_point = {pt}\nangle = {deg:.1f}\n"
                                   f"magnitude = {m:.2f}")
    out = []
    for fam, name in ((+1, "across, rising"), (-1, "across, falling")):
        out.append(f'[[field]]\nname = "{name}"\nkind = "line"  # d and -d the same furrow: '
                   "the two charts' vectors meet at the seam\n" + "\n".join(tables[fam]))
    return "\n\n".join(out)


#: the palm's flexion creases at the finger joints: fewer, longer, deeper furrows than
#: the knuckles' (joint_cluster arguments per joint kind)
PALM_CLUSTERS = {
    "mcp": {"count": (1, 2), "spacing": 2.4, "depth": (0.4, 0.7), "width": (1.0, 1.3),
            "length": (0.6, 0.9)},
    "pip": {"count": (2, 3), "spacing": 1.6, "depth": (0.4, 0.7), "width": (0.9, 1.2),
            "length": (0.6, 0.92)},
    "dip": {"count": (1, 2), "spacing": 1.4, "depth": (0.35, 0.6), "width": (0.8, 1.0),
            "length": (0.6, 0.9)},
    "thumb_mcp": {"count": (1, 2), "spacing": 2.0, "depth": (0.4, 0.7), "width": (1.0, 1.3),
                  "length": (0.6, 0.9)},
    "thumb_ip": {"count": (1, 2), "spacing": 1.6, "depth": (0.4, 0.6), "width": (0.9, 1.1),
                 "length": (0.6, 0.9)},
}


def place_wrinkles(aged: bool = False, seed: int = 0, part=None) -> list:
    """The hand's large wrinkles: joint clusters on the back, flexion creases on the palm.

    :func:`skinwrinkles.wrinkles.placement.finger_joint_clusters` once on the dorsal
    chart and once on the palmar one (each time the other chart's vertices, and the
    seam's, carry no weight, so that no furrow crosses the seam: a Bezier curve lives
    in one chart's texture space). The back gets the knuckle clusters
    (``CLUSTER_LAYOUT``, or the aged hand's ``AGED_CLUSTERS`` of
    ``tools/place_wrinkles.py``), the palm :data:`PALM_CLUSTERS`, its furrows named
    ``palm-...``, seeded by ``seed + 1``, and its two transverse creases
    (:func:`palm_creases`).
    """
    import dataclasses
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.wrinkles.placement import finger_joint_clusters
    part = part or load_part("hand")
    layout = None
    if aged:
        layout = _tool("place_wrinkles").AGED_CLUSTERS
    # keep off the seam: a cut uses only edges with both ends free, so none touches it
    near_seam = np.zeros(part.n_vertices, dtype=bool)
    near_seam[part.groups["seam"]] = True
    out = []
    for chart, lay, sd, prefix in (("dorsal", layout, seed, ""),
                                   ("palmar", PALM_CLUSTERS, seed + 1, "palm-")):
        p = part.copy()
        off = ~np.isin(np.arange(p.n_vertices), p.groups[chart]) | near_seam
        p.weights[off] = 0.0
        ws = finger_joint_clusters(p, p.UV, layout=lay, wrap_u=False, seed=sd)
        out += [dataclasses.replace(w, name=prefix + w.name) for w in ws]
    return out + palm_creases(part)


#: the palm's two transverse creases: (name, the metacarpals they cross, where along
#: them, depth, width, taper at the start and the end, mm)
PALM_CREASES = [("distal", ("metacarpal3.L", "metacarpal4.L"), 0.75, 0.7, 1.4, 8.0, 5.0),
                ("proximal", ("metacarpal1.L", "metacarpal2.L"), 0.55, 0.65, 1.4, 5.0, 8.0)]


def palm_creases(part) -> list:
    """The palm's distal and proximal transverse creases as large wrinkles.

    Each is the cut of the palm (the palmar chart off the seam) by the plane across
    the named metacarpals at a fraction of their length
    (:func:`skinwrinkles.wrinkles.placement.plane_cut_wrinkle`), through the palm's
    vertex under that point; named ``palm-crease-...``, r = 1.
    """
    from skinwrinkles.wrinkles.placement import plane_cut_wrinkle
    n = part.n_vertices
    free = np.isin(np.arange(n), part.groups["palmar"])
    free &= ~np.isin(np.arange(n), part.groups["seam"])
    nd = np.asarray(part.meta["plane_normal"], dtype=np.float64)
    c = np.flatnonzero(free)
    out = []
    for name, bones, t, depth, width, taper, taper_end in PALM_CREASES:
        ids = [part.bone_names.index(b) for b in bones]
        h = part.bone_heads[ids].mean(axis=0)
        tl = part.bone_tails[ids].mean(axis=0)
        x = h + t * (tl - h)
        d = part.V[c] - x
        off = np.linalg.norm(d - np.outer(d @ nd, nd), axis=1)
        origin = part.V[c[int(np.argmin(off + 100.0 * (d @ nd > 0)))]]   # on the palm side
        w = plane_cut_wrinkle(part.V, part.F, part.UV, origin, _unit(tl - h), mask=free,
                              radius=40.0, trim=0.15, name=f"palm-crease-{name}",
                              depth=depth, width=width, r=1.0, taper=taper,
                              taper_end=taper_end)
        if w is not None:
            out.append(w)
    return out


def update_scene(name: str) -> None:
    """Rewrite the [[field]] and [[large.wrinkles]] tables of ``scenes/NAME.toml`` in place.

    The fields go between ``method = "uv"`` and ``# -- end of texture space``; the
    wrinkles replace every ``[[large.wrinkles]]`` table before ``# -- end of
    large-scale wrinkles``. The rest of the file is kept as it is.
    """
    mod = _tool("place_wrinkles")
    path = DATA.parent.parent / "scenes" / f"{name}.toml"
    s = path.read_text()
    a = s.index('method = "uv"\n') + len('method = "uv"\n')
    b = s.index("# -- end of texture space")
    boost = 0.15 if name.endswith("_aged") else 0.0
    s = s[:a] + "\n" + field_tables(boost=boost) + "\n" + s[b:]
    a = s.index("[[large.wrinkles]]")
    b = s.index("# -- end of large-scale wrinkles")
    ws = place_wrinkles(aged=name.endswith("_aged"))
    s = s[:a] + mod.wrinkles_toml(ws) + s[b:]
    path.write_text(s)
    print(f"{path.name}: {len(ws)} wrinkles")


def picture(path: str) -> None:
    """The UV layout: each chart's triangles, flipped ones red."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from skinwrinkles.mesh.parts import load_part
    p = load_part("hand")
    sa = signed_areas(p.UV, p.F)
    side = np.isin(p.F[:, 0], p.groups["dorsal"])
    col = np.where(side[:, None], [[0.95, 0.75, 0.6]], [[0.7, 0.8, 0.95]])
    col[sa <= 0] = [1, 0, 0]
    fig, ax = plt.subplots(figsize=(8, 8))
    ax.add_collection(PolyCollection(p.UV[p.F], facecolors=col, edgecolors="k", linewidths=0.2))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_aspect("equal")
    ax.set_title("bundled hand: dorsal chart (left), palmar chart (right)")
    fig.savefig(path, dpi=100)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fields", action="store_true", help="print hand.toml's [[field]] tables")
    ap.add_argument("--picture", help="write a PNG of the UV layout")
    ap.add_argument("--scene", choices=("hand", "hand_aged"),
                    help="rewrite the scene's [[field]] and [[large.wrinkles]] tables")
    ap.add_argument("--wrinkles", choices=("hand", "hand_aged"),
                    help="print the scene's [[large.wrinkles]] tables")
    ap.add_argument("--out", default=str(DATA / "hand.npz"))
    a = ap.parse_args(argv)
    if a.fields:
        print(field_tables())
        return 0
    if a.scene:
        update_scene(a.scene)
        return 0
    if a.wrinkles:
        mod = _tool("place_wrinkles")
        ws = place_wrinkles(aged=a.wrinkles == "hand_aged")
        print(f"# {len(ws)} wrinkles placed by tools/make_whole_hand.py --wrinkles {a.wrinkles}")
        print(mod.wrinkles_toml(ws))
        return 0
    if a.picture:
        picture(a.picture)
        return 0
    arrays, report = build()
    _save_npz(Path(a.out), arrays)
    for k, v in report.items():
        print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
