"""Many wrinkles in proportionate time: the grid over texture space and the vertex ->
triangle incidence give bit for bit what the scans of every vertex and triangle gave.

The scans are kept here as the reference (``old_triangles_near_wrinkles``, the code
before the grid, and ``wrinkle_field`` without a grid, which still scans)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse

from skinwrinkles.mesh.geometry import wrap_du
from skinwrinkles.texture.uv import as_texture_space, uv_and_wrap
from skinwrinkles.wrinkles import refinement
from skinwrinkles.wrinkles.large_scale import (LargeOptions, VertexGrid, Wrinkle, WrinkleSet,
                                               control_points, nearest_on_curve, vertex_metric,
                                               wrinkle_field)
from skinwrinkles.wrinkles.refinement import (refine_mesh, triangles_near_wrinkles,
                                              triangles_of, vertex_triangles)

from test_large_wrinkles import cylinder, patch


def old_triangles_near_wrinkles(V, F, UV, wrinkles, options, wrap_u=None, lengths=None):
    """The code before the grid: every wrinkle scans every vertex and every triangle."""
    ts = as_texture_space(UV, wrap_u)
    m = len(F)
    target = np.full(m, np.inf)
    if not wrinkles:
        return target
    if lengths is None:
        E, FE = refinement._edges(F)
        lengths = refinement._lengths(V, E)[FE]
    hmax_t = lengths.max(axis=1)
    hmax = float(hmax_t.max())
    G = vertex_metric(V, F, ts)
    dist = np.full(len(V), np.inf)
    past = np.full(len(V), np.inf)
    hit = np.zeros(len(V), bool)
    for wr in wrinkles:
        limit = options.band * wr.width
        f = wrinkle_field(ts, G, wr, options.band, reach=limit + hmax)
        if len(f.ids) == 0:
            continue
        dist[f.ids] = f.distance
        past[f.ids] = f.past_end
        hit[f.ids] = True
        tri = np.flatnonzero(hit[F].any(axis=1))
        Ft = F[tri]
        dmin = dist[Ft].min(axis=1) - hmax_t[tri]
        pmin = past[Ft].min(axis=1) - hmax_t[tri]
        dist[f.ids] = np.inf
        past[f.ids] = np.inf
        hit[f.ids] = False
        taper = wr.taper_mm
        near = (dmin < limit) & (pmin < max(taper, 0.0) + (0.0 if taper > 0 else 1e-9))
        grow = np.maximum(1.0, np.maximum(dmin[near], 0.0) / (2.0 * wr.width))
        h = options.refine_fraction * wr.width * grow ** options.refine_grading
        h = np.where(dmin[near] <= 0.0, options.refine_core * h, h)
        idx = tri[near]
        target[idx] = np.minimum(target[idx], h)
    return target


def old_snap_to_furrows(V, F, UV, P, origin, V0, F0, UV0, wrinkles, options, wrap_u=None):
    """The code before the grid: every wrinkle scans every vertex and every triangle."""
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    ts0 = as_texture_space(UV0, wrap_u)
    n0, n = len(V0), len(V)
    # the input triangle of each new vertex, when all its triangles agree
    tri_of = np.full(n, -1)
    lo = np.full(n, np.iinfo(np.int64).max)
    hi = np.full(n, -1)
    for k in range(3):
        np.minimum.at(lo, F[:, k], origin)
        np.maximum.at(hi, F[:, k], origin)
    inside = (lo == hi) & (np.arange(n) >= n0)
    tri_of[inside] = lo[inside]
    # mean length of the edges at each vertex (mm)
    el = np.linalg.norm(V[F] - V[F[:, [1, 2, 0]]], axis=2)       # edge k: corner k -> k+1
    esum = np.zeros(n)
    ecnt = np.zeros(n)
    for k in range(3):
        for c in (k, (k + 1) % 3):
            np.add.at(esum, F[:, c], el[:, k])
            np.add.at(ecnt, F[:, c], 1.0)
    h = esum / np.maximum(ecnt, 1.0)
    G = vertex_metric(V, F, UV, wrap_u)   # (UV, wrap_u) unpacked above
    # angle limits against the mesh before any snapping (the triangles never change here)
    ang_limit = np.maximum(0.5 * refinement._min_angles(V, F), refinement.ANGLE_FLOOR * refinement._min_angles(V0, F0).min())
    UV = UV.copy()
    ts = ts0.with_UV(UV)            # shares UV: sees every move below
    V = V.copy()
    locked = ~inside
    moved_any = np.zeros(n, bool)
    for wr in wrinkles:
        f = wrinkle_field(ts, G, wr, options.band, reach=options.band * wr.width)
        sel = (~locked[f.ids]) & (f.past_end <= 0.0) & (f.distance < options.snap * h[f.ids])
        ids = f.ids[sel]
        if len(ids) == 0:
            continue
        C = control_points(wr, wrap_u)
        _, delta = nearest_on_curve(UV[ids], G[ids], C, wrap_u)
        target = UV[ids] - delta
        # stay inside the input triangle (a little margin off its edges)
        Ct = refinement._corner_uv(ts0, F0[tri_of[ids]])
        tu = target.copy()
        if wrap_u:
            tu[:, 0] = Ct[:, 0, 0] + wrap_du(tu[:, 0] - Ct[:, 0, 0])
        bc = refinement._barycentric(Ct, tu)
        ok = (bc > 1e-6).all(axis=1)
        ids, target = ids[ok], target[ok]
        if wrap_u:
            target[:, 0] = np.mod(target[:, 0], 1.0)
        # the triangles these moves can change, and their state before
        touched = np.zeros(n, bool)
        touched[ids] = True
        tri0 = np.flatnonzero(touched[F].any(axis=1))
        before = refinement._signed_uv_areas(ts, F[tri0])
        old = UV[ids].copy()
        oldV = V[ids].copy()
        UV[ids] = target
        V[ids] = refinement._position(UV[ids], tri_of[ids], V0, F0, ts0)
        while len(ids):   # each pass undoes at least one move, so this ends
            touched[:] = False
            touched[ids] = True
            sel = touched[F[tri0]].any(axis=1)
            tri = tri0[sel]
            after = refinement._signed_uv_areas(ts, F[tri])
            # no fold, and no triangle much thinner than it was
            bad = tri[(np.sign(after) != np.sign(before[sel])) |
                      (refinement._min_angles(V, F[tri]) < ang_limit[tri])]
            if len(bad) == 0:
                break
            undo = np.zeros(n, bool)
            undo[F[bad].ravel()] = True
            back = undo[ids]
            UV[ids[back]] = old[back]
            V[ids[back]] = oldV[back]
            ids, old, oldV = ids[~back], old[~back], oldV[~back]
        locked[ids] = True
        moved_any[ids] = True
    mv = np.flatnonzero(moved_any)
    if len(mv):
        bc, corners = refinement._bary_in(UV[mv], tri_of[mv], F0, ts0)
        keep = np.ones(n)
        keep[mv] = 0.0
        rows = np.repeat(mv, 3)
        S = scipy.sparse.csr_matrix((bc.ravel(), (rows, corners.ravel())), shape=P.shape)
        P = (scipy.sparse.diags(keep) @ P + S).tocsr()
    return V, UV, P, int(len(mv))


def random_wrinkles(rng, k, seam=False, long=False):
    out = []
    for i in range(k):
        c = rng.uniform(0.05, 0.95, 2)
        d = rng.normal(size=2)
        d *= (rng.uniform(0.05, 0.6) if long else rng.uniform(0.01, 0.15)) / np.linalg.norm(d)
        pts = np.array([c + s * d for s in (-0.5, -1 / 6, 1 / 6, 0.5)])
        pts += rng.normal(scale=0.01, size=pts.shape)
        if seam:
            pts[:, 0] = np.mod(pts[:, 0] - c[0] + rng.uniform(-0.05, 0.05), 1.0)
        pts = np.clip(pts, 0.0, 1.0)
        out.append(Wrinkle(name=f"w{i}", control=pts.tolist(), depth=rng.uniform(0.2, 1.5),
                           width=rng.uniform(0.3, 2.0),
                           taper=None if i % 3 else float(rng.choice([0.0, 1.0]))))
    return out


def meshes():
    """A stretched, jittered patch and a cylinder whose seam the wrinkles cross."""
    rng = np.random.default_rng(7)
    V, F, UV = patch(24, 40.0)
    V = V * np.array([1.0, 0.4, 1.0]) + rng.normal(scale=0.2, size=V.shape)
    yield "patch", V, F, UV, False
    V, F, UV = cylinder(40, 16, 8.0, 30.0, shift=0.3)
    yield "cylinder", V, F, UV, True


def same_field(a, b):
    for name in ("ids", "distance", "past_end", "t", "tangent", "fade", "profile"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and x.dtype == y.dtype, name
        assert np.array_equal(x, y), name


@pytest.mark.parametrize("which", ["patch", "cylinder"])
def test_grid_finds_the_same_vertices_as_the_scan(which):
    _, V, F, UV, wrap = next(m for m in meshes() if m[0] == which)
    ts = as_texture_space(UV, wrap)
    G = vertex_metric(V, F, ts)
    grid = VertexGrid(ts, G)
    rng = np.random.default_rng(1)
    crossing = 0
    for wr in random_wrinkles(rng, 60, seam=wrap) + random_wrinkles(rng, 10, seam=wrap, long=True):
        C = control_points(wr, wrap)
        crossing += wrap and (C[:, 0].min() < 1.0 < C[:, 0].max() or C[:, 0].min() < 0.0)
        for reach in (0.5 * wr.width, 6.0 * wr.width, 6.0 * wr.width + 5.0, 1e4):
            same_field(wrinkle_field(ts, G, wr, 6.0, reach=reach, grid=grid),
                       wrinkle_field(ts, G, wr, 6.0, reach=reach))
    if wrap:
        assert crossing > 10          # the seam is exercised


def test_incidence_gives_the_triangles_a_mask_scan_gives():
    V, F, UV = patch(12, 20.0)
    inc = vertex_triangles(F, len(V))
    rng = np.random.default_rng(3)
    for k in (0, 1, 5, 40, len(V)):
        ids = np.sort(rng.choice(len(V), k, replace=False))
        mask = np.zeros(len(V), bool)
        mask[ids] = True
        assert np.array_equal(triangles_of(ids, inc), np.flatnonzero(mask[F].any(axis=1)))


@pytest.mark.parametrize("which", ["patch", "cylinder"])
def test_targets_are_bit_identical_to_the_scans(which):
    _, V, F, UV, wrap = next(m for m in meshes() if m[0] == which)
    rng = np.random.default_rng(11)
    opts = LargeOptions(band=4.0)
    for _ in range(3):
        wrs = random_wrinkles(rng, 25, seam=wrap)
        new = triangles_near_wrinkles(V, F, UV, wrs, opts, wrap_u=wrap)
        old = old_triangles_near_wrinkles(V, F, UV, wrs, opts, wrap_u=wrap)
        assert np.isfinite(new).any()
        assert np.array_equal(new, old)


@pytest.mark.parametrize("which", ["patch", "cylinder"])
def test_refined_meshes_and_wrinkle_sets_are_bit_identical(which, monkeypatch):
    _, V, F, UV, wrap = next(m for m in meshes() if m[0] == which)
    rng = np.random.default_rng(5)
    wrs = random_wrinkles(rng, 12, seam=wrap)
    opts = LargeOptions(band=3.0)
    W = rng.uniform(size=(len(V), 3))
    new = refine_mesh(V, F, UV, wrs, opts, attributes={"w": W}, wrap_u=wrap,
                      return_interpolation=True)
    with monkeypatch.context() as mp:
        mp.setattr(refinement, "triangles_near_wrinkles", old_triangles_near_wrinkles)
        mp.setattr(refinement, "snap_to_furrows", old_snap_to_furrows)
        old = refine_mesh(V, F, UV, wrs, opts, attributes={"w": W}, wrap_u=wrap,
                          return_interpolation=True)
    assert len(new[1]) > len(F)
    rep = refinement.RefineReport()
    refine_mesh(V, F, UV, wrs, opts, wrap_u=wrap, report=rep)
    assert rep.snapped > 0            # the snapping is exercised
    for a, b in zip(new[:3], old[:3]):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert np.array_equal(new[3]["w"], old[3]["w"])
    assert (new[4] != old[4]).nnz == 0
    # the WrinkleSet over the refined mesh: every field as a scan finds it
    V2, F2, UV2 = new[:3]
    ws = WrinkleSet(V2, F2, UV2, wrs, opts, wrap_u=wrap)
    ts = as_texture_space(UV2, wrap)
    total = np.zeros(len(V2))
    for wr, f in zip(wrs, ws.fields):
        ref = wrinkle_field(ts, ws.G, wr, opts.band, options=opts)
        same_field(f, ref)
        total[ref.ids] += ref.profile
    assert np.array_equal(ws.displacement(), total)
    # an edit goes through the grid too
    ws.update(2, depth=0.3, width=1.1)
    same_field(ws.fields[2], wrinkle_field(ts, ws.G, ws.wrinkles[2], opts.band, options=opts))


def test_grid_copes_with_degenerate_metrics_and_one_vertex():
    V, F, UV = patch(6, 10.0)
    ts = as_texture_space(UV, False)
    G = vertex_metric(V, F, ts)
    G[::7] = 0.0                      # no stretch information: lam clamps to 1e-300
    G[3] = np.nan
    grid = VertexGrid(ts, G)
    wr = Wrinkle(control=[[0.2, 0.2], [0.3, 0.3], [0.4, 0.3], [0.5, 0.5]], width=0.5)
    for reach in (0.1, 3.0, 1e6):
        same_field(wrinkle_field(ts, G, wr, 6.0, reach=reach, grid=grid),
                   wrinkle_field(ts, G, wr, 6.0, reach=reach))
    one = VertexGrid(as_texture_space(UV[:1], False), G[:1])
    assert np.array_equal(one.candidates(control_points(wr), 1e6), [0])
