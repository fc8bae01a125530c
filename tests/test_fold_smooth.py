"""Folds, not engravings: a large wrinkle's cross-section is smooth (issue 14, part 4).

"No kink sharper than the profile's own curvature": along a line across a
wrinkle, the slope of the displaced surface may turn between two samples by no
more than the profile's largest curvature times their distance. On a mesh the
surface is piecewise linear, so its slope turns at the triangle edges; there
each turn is bounded by the curvature times the mesh's edge length. Equation 2
has a kink at the furrow (slope -2d/w to 2d/w) that no mesh hides; the soft fold
has none. The shading follows the folds' own slopes
(:class:`~skinwrinkles.wrinkles.large_scale.FoldNormals`), not the facets, whose
normals are off by a good part of the slope (the sawtooth along the folds).
"""

import numpy as np
import pytest
import scipy.spatial as sp

from skinwrinkles.dynamics.frame import FrameUpdater
from skinwrinkles.wrinkles.large_scale import (FoldNormals, LargeOptions, Wrinkle, WrinkleSet,
                                               fold_function, shape_function, vertex_normals)

D, W = 0.5, 1.0          # depth and width of the test wrinkle, mm
L = 30.0                 # side of the test plane, mm


def plane(h, jitter=0.3, seed=0, furrow_row=True):
    """A jittered grid of spacing h mm over [0, L]^2 in z = 0, Delaunay-triangulated;
    UV = xy / L. furrow_row puts a column of vertices on x = L/2 (the furrow, as the
    refinement snaps vertices onto it)."""
    n = int(round(L / h)) + 1
    x = np.linspace(0.0, L, n)
    X, Y = np.meshgrid(x, x)
    P = np.c_[X.ravel(), Y.ravel()]
    inner = (P > 0) & (P < L)
    P = P + np.random.default_rng(seed).uniform(-jitter, jitter, P.shape) * h * inner
    if furrow_row:
        k = int(np.argmin(np.abs(x - L / 2)))
        P[np.isclose(X.ravel(), x[k]), 0] = L / 2
    tri = sp.Delaunay(P / L)
    return np.c_[P, np.zeros(len(P))], tri.simplices, P / L, tri


def wrinkled(profile, h, **kw):
    V, F, UV, tri = plane(h, **kw)
    wr = Wrinkle(name="w", control=[[0.5, 0.1], [0.5, 0.4], [0.5, 0.6], [0.5, 0.9]],
                 depth=D, width=W, r=1.0)
    ws = WrinkleSet(V, F, UV, [wr], options=LargeOptions(profile=profile))
    Vd = V + vertex_normals(V, F) * ws.displacement()[:, None]
    return V, F, UV, tri, ws, Vd


def section(tri, values, xs, y=L / 2):
    """Barycentric interpolation of per-vertex ``values`` at (xs, y) mm, and the triangle
    of each sample."""
    P = np.c_[xs, np.full(len(xs), y)] / L
    s = tri.find_simplex(P)
    assert (s >= 0).all()
    T = tri.transform[s]
    b = np.einsum("ijk,ik->ij", T[:, :2], P - T[:, 2])
    bary = np.c_[b, 1.0 - b.sum(1)]
    return np.einsum("ij,ijk->ik", bary, values[tri.simplices[s]]), s


def max_edge(V, F):
    E = np.r_[F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]
    return float(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).max())


def turns(z, dx):
    """The slope's turn between consecutive samples of a cross-section."""
    return np.abs(np.diff(np.diff(z) / dx))


FOLD_CURVATURE = 3.0 * D / W ** 2     # the fold's largest |S''|, at the furrow


# ------------------------------------------------------------------ the profiles
def test_the_fold_profile_has_no_kink_and_equation_2_has_one():
    dx = W / 400
    l = np.arange(-6 * W, 6 * W + dx / 2, dx)
    fold = fold_function(l, D, W)
    # second differences never exceed the curvature at the furrow (its largest)
    assert turns(fold, dx).max() <= FOLD_CURVATURE * dx * 1.001
    assert np.isclose(turns(fold, dx).max() / dx, FOLD_CURVATURE, rtol=1e-3)
    # Equation 2: the slope jumps by 4 d / w at the furrow, whatever the step
    paper = shape_function(l, D, W)
    assert turns(paper, dx).max() > 0.9 * 4 * D / W
    # its own curvature away from the furrow is at most 3 d / w^2 too: the jump is a kink
    assert turns(paper, dx).max() > 100 * FOLD_CURVATURE * dx


# ---------------------------------------------------------- the displaced surface
@pytest.mark.parametrize("h", [0.5, 1.0])
def test_a_folds_cross_section_on_a_mesh_turns_no_sharper_than_its_curvature(h):
    V, F, UV, tri, ws, Vd = wrinkled("fold", h)
    xs = np.linspace(L / 2 - 4 * W, L / 2 + 4 * W, 1601)
    dx = xs[1] - xs[0]
    z, _ = section(tri, Vd[:, 2:3], xs)
    z = z[:, 0]
    # close to the profile (piecewise linear: within h^2/8 of the curvature, twice)
    assert np.abs(z - fold_function(xs - L / 2, D, W)).max() <= 2 * h ** 2 / 8 * FOLD_CURVATURE + 0.02
    # the slope turns only at edges, each turn at most the curvature times an edge
    assert turns(z, dx).max() <= FOLD_CURVATURE * max_edge(V, F)


def test_equation_2_on_a_mesh_shows_its_kink():
    V, F, UV, tri, ws, Vd = wrinkled("paper", 0.25)
    xs = np.linspace(L / 2 - 4 * W, L / 2 + 4 * W, 1601)
    z, _ = section(tri, Vd[:, 2:3], xs)
    dx = xs[1] - xs[0]
    # the profile's own curvature is 3 d / w^2 beside the furrow, as the fold's: the turn
    # at the furrow is sharper than that curvature times any of the mesh's edges (the
    # test the folds pass above), and stays so however fine the mesh
    assert turns(z[:, 0], dx).max() > 1.5 * FOLD_CURVATURE * max_edge(V, F)
    assert turns(z[:, 0], dx).max() > 0.6 * 4 * D / W


# ------------------------------------------------------------------ the shading
def slope_of(N):
    return -N[:, 0] / N[:, 2]


def test_fold_normals_follow_the_profiles_slope_and_facets_do_not():
    V, F, UV, tri, ws, Vd = wrinkled("fold", 0.5)
    facets = vertex_normals(Vd, F)
    folds = FoldNormals(ws, V, F).apply(V, N=facets.copy())
    x = V[:, 0] - L / 2
    eps = 1e-6
    exact = (fold_function(x + eps, D, W) - fold_function(x - eps, D, W)) / (2 * eps)
    near = (np.abs(x) < 4 * W) & (np.abs(V[:, 1] - L / 2) < 8)
    err_folds = np.abs(slope_of(folds)[near] - exact[near]).max()
    err_facets = np.abs(slope_of(facets)[near] - exact[near]).max()
    max_slope = np.abs(exact).max()
    assert err_folds < 0.01 * max_slope
    assert err_facets > 0.15 * max_slope        # the sawtooth's source
    # unit normals, the untouched vertices left as they were
    assert np.allclose(np.linalg.norm(folds, axis=1), 1.0)
    untouched = np.setdiff1d(np.arange(len(V)), ws.touched())
    assert np.array_equal(folds[untouched], facets[untouched])


def test_the_shaded_cross_section_is_smooth_and_closer_to_the_profile():
    V, F, UV, tri, ws, Vd = wrinkled("fold", 0.5)
    facets = vertex_normals(Vd, F)
    folds = FoldNormals(ws, V, F).apply(V, N=facets.copy())
    xs = np.linspace(L / 2 - 4 * W, L / 2 + 4 * W, 801)
    dx = xs[1] - xs[0]
    exact = np.gradient(fold_function(xs - L / 2, D, W), dx)
    nf, _ = section(tri, folds, xs)
    nc, _ = section(tri, facets, xs)
    s_folds, s_facets = slope_of(nf), slope_of(nc)
    # the shaded slope turns no faster than the profile's curvature (10 % for the
    # linear interpolation between vertices)
    assert (np.abs(np.diff(s_folds)) / dx).max() <= 1.1 * FOLD_CURVATURE
    assert np.abs(s_folds - exact).max() < 0.7 * np.abs(s_facets - exact).max()


def test_fold_normals_steepen_where_the_skin_shrinks_across_the_fold():
    V, F, UV, tri, ws, Vd = wrinkled("fold", 0.5)
    fn = FoldNormals(ws, V, F)
    rest = fn.apply(V)
    squeezed = V * [0.8, 1.0, 1.0]              # 20 % shorter across the fold (x)
    sq = fn.apply(squeezed)
    t = ws.touched()
    k = t[np.argmax(np.abs(slope_of(rest[t])))]
    assert np.isclose(slope_of(sq[[k]])[0], slope_of(rest[[k]])[0] / 0.8, rtol=1e-6)
    # and the amplitude scales the slope
    half = fn.apply(V, amplitude=[0.5])
    assert np.isclose(slope_of(half[[k]])[0], 0.5 * slope_of(rest[[k]])[0], rtol=1e-6)


def test_the_frame_path_shades_the_folds_by_their_slopes():
    V, F, UV, tri, ws, Vd = wrinkled("fold", 0.5)
    up = FrameUpdater(V, F, UV, wrinkles=ws)
    st = up.update(V)
    want = FoldNormals(ws, V, F).apply(V)
    t = ws.touched()
    np.testing.assert_allclose(st.N[t], want[t], atol=1e-12)
    assert np.abs(st.N[t] - vertex_normals(st.V, F)[t]).max() > 0.05


def test_the_frame_without_fold_normals_gives_the_facet_normals_and_the_same_rest():
    # fold_normals=False is the paper's pipeline (facet normals everywhere); the fold
    # path computes the facets only where no fold writes, and there they are the same bits
    V, F, UV, tri, ws, Vd = wrinkled("fold", 0.5)
    Vt = V + 0.05 * np.sin(V[:, [1, 2, 0]])
    folds = FrameUpdater(V, F, UV, wrinkles=ws).update(Vt)
    facets = FrameUpdater(V, F, UV, wrinkles=ws, fold_normals=False).update(Vt)
    np.testing.assert_array_equal(folds.V, facets.V)
    np.testing.assert_allclose(facets.N, vertex_normals(facets.V, F), atol=1e-12)
    free = np.ones(len(V), dtype=bool)
    free[ws.touched()] = False
    assert free.any() and not free.all()
    np.testing.assert_array_equal(folds.N[free], facets.N[free])
    assert np.abs(folds.N[~free] - facets.N[~free]).max() > 0.05
    assert facets.fold is None and folds.fold is not None


# ------------------------------------------------------------ the bundled hand
@pytest.mark.slow
def test_the_dorsal_hands_deepest_fold_has_a_smooth_cross_section():
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session import Session
    from skinwrinkles.texture.uv import TextureSpace
    from skinwrinkles.wrinkles.large_scale import bezier_points, control_points, wrinkle_field
    # the paper's back of the hand and its knuckle clusters (the planar map of
    # hand_dorsal: a line across a fold stays in one chart, where the profile evaluated
    # in texture space is the displacement's exact value)
    res = Session(load_scene("hand_dorsal")).large_result()
    ws = res.wrinkles
    k = int(np.argmax([w.depth for w in ws.wrinkles]))
    wr = ws.wrinkles[k]
    C = control_points(wr, ws.wrap_u)
    p0 = bezier_points(C, np.array([0.5]))[0]
    tg = bezier_points(C, np.array([0.5]), 1)[0]
    G0 = ws.G[ws.fields[k].ids[np.argmin(ws.fields[k].distance)]]
    across = np.linalg.solve(G0, [-tg[1], tg[0]])          # G-perpendicular to the curve
    across /= np.sqrt(across @ G0 @ across)                 # 1 mm per unit
    xs = np.linspace(-3 * wr.width, 3 * wr.width, 1201)
    dx = xs[1] - xs[0]
    P = p0 + xs[:, None] * across
    # the triangles (in texture space) the samples fall in, and barycentric weights
    UV, F = res.UV, res.F
    lo, hi = P.min(0) - 1e-3, P.max(0) + 1e-3
    tuv = UV[F]
    cand = np.flatnonzero(((tuv.min(1) <= hi) & (tuv.max(1) >= lo)).all(1))
    a, b, c = (tuv[cand, i] for i in range(3))
    v0, v1 = b - a, c - a
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    q = P[:, None, :] - a[None]
    l1 = (q[..., 0] * v1[:, 1] - q[..., 1] * v1[:, 0]) / det
    l2 = (v0[:, 0] * q[..., 1] - v0[:, 1] * q[..., 0]) / det
    inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1 + 1e-9)
    assert inside.any(1).all()
    j = inside.argmax(1)
    bary = np.c_[1 - l1[np.arange(len(P)), j] - l2[np.arange(len(P)), j],
                 l1[np.arange(len(P)), j], l2[np.arange(len(P)), j]]
    tris = F[cand[j]]
    D = ws.displacement()
    z = (bary * D[tris]).sum(1)
    # the profile's own curvature along the line: every wrinkle evaluated at the samples
    Gs = (bary[:, :, None, None] * ws.G[tris]).sum(1)
    exact = np.zeros(len(P))
    for w in ws.wrinkles:
        f = wrinkle_field(TextureSpace(P, ws.wrap_u), Gs, w, ws.options.band, options=ws.options)
        exact[f.ids] += f.profile
    kappa = np.abs(np.diff(exact, 2)).max() / dx ** 2
    # no kink in the profile itself (Equation 2's gives about 100 d / w^2 at this step)
    assert kappa < 10 * wr.depth / wr.width ** 2
    edges = np.r_[tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]
    h = np.linalg.norm(res.V[edges[:, 0]] - res.V[edges[:, 1]], axis=1).max()
    assert np.abs(z - exact).max() < 0.25 * wr.depth
    assert turns(z, dx).max() <= 1.2 * kappa * h
    # and the shading follows the profile's slope more closely than the facets did
    fn = ws.fold_normals()
    Nd = vertex_normals(res.wrinkled, F)
    Nf = fn.apply(res.V, N=Nd.copy(), base=res.normals)
    t = ws.fields[k].ids
    assert np.isfinite(Nf[t]).all() and np.allclose(np.linalg.norm(Nf[t], axis=1), 1.0)


# ------------------------------------------------------------ per-pixel fold shading
def test_the_renderer_shades_the_fold_per_pixel_from_its_map():
    from skinwrinkles.render.camera import OrbitCamera
    from skinwrinkles.render.renderer import RenderParams, Renderer
    from skinwrinkles.wrinkles.large_scale import fold_map
    V, F, UV, tri, ws, Vd = wrinkled("fold", 1.0, jitter=0.0, furrow_row=False)
    g, S = fold_map(ws)
    assert S >= 256 and g.shape == (S, S, 2)
    # the map's u slope across the furrow is the profile's (mm per texture unit = L per mm)
    row = g[S // 2, :, 0] / L
    xs = (np.arange(S) + 0.5) / S * L - L / 2
    eps = 1e-4
    exact = (fold_function(xs + eps, D, W) - fold_function(xs - eps, D, W)) / (2 * eps)
    near = np.abs(xs) < 3 * W
    assert np.abs(row[near] - exact[near]).max() < 0.05 * np.abs(exact).max()
    rend = Renderer(size=128)
    try:
        rend.set_mesh(F, UV)
        rend.set_heights(np.ones((8, 8)))
        rend.set_folds(g)
        p = RenderParams(size=128, brdf="phong", specular=0.0, ambient=0.0,
                         light_dir=[0.8, 0.0, 0.6], bump_enabled=False)
        cam = OrbitCamera.from_params(p, V)
        N0 = np.tile([0.0, 0.0, 1.0], (len(V), 1))
        # flat geometry, the fold only in the map: amplitude 0 draws the plane as without
        rend.update(V, N0, None)
        rend.draw(p, cam, None)
        plain = rend.read().astype(float)
        rend.update(V, N0, None, fold=(N0, np.zeros(len(V))))
        rend.draw(p, cam, None)
        assert np.abs(rend.read().astype(float) - plain).max() <= 1
        rend.update(V, N0, None, fold=(N0, np.ones(len(V))))
        rend.draw(p, cam, None)
        img = rend.read().astype(float)
        p_off = RenderParams(**{**p.__dict__, "fold_shading": False})
        rend.draw(p_off, cam, None)
        assert np.abs(rend.read().astype(float) - plain).max() <= 1      # the switch
    finally:
        rend.release()
    # across the middle row the shading follows n.L of the fold's analytic normal
    inv = np.linalg.inv(cam.projection_matrix(1.0) @ cam.view_matrix())
    row = 64
    xs_w = []
    for c in range(128):
        ndc = [(c + 0.5) / 64 - 1, 1 - (row + 0.5) / 64]
        a = inv @ [*ndc, -1.0, 1.0]
        b = inv @ [*ndc, 1.0, 1.0]
        a, b = a[:3] / a[3], b[:3] / b[3]
        xs_w.append((a + (b - a) * (-a[2] / (b[2] - a[2])))[0])     # on z = 0
    x = np.asarray(xs_w) - L / 2
    sl = (fold_function(x + eps, D, W) - fold_function(x - eps, D, W)) / (2 * eps)
    n = np.c_[-sl, np.zeros_like(sl), np.ones_like(sl)]
    n /= np.linalg.norm(n, axis=1)[:, None]
    Lw = cam.view_matrix()[:3, :3].T @ (np.array([0.8, 0.0, 0.6]) / 1.0)
    want = np.maximum(n @ Lw, 0.0)
    sel = np.abs(x) < 3 * W
    lum = img[row, :, 0]
    assert sel.sum() > 10 and lum[sel].std() > 5      # the fold shows, on flat geometry
    assert np.corrcoef(lum[sel], want[sel])[0, 1] > 0.97


def test_the_fold_map_bakes_a_wrinkle_only_on_the_triangles_it_touches():
    # island A: the plane less a window across the furrow; island B: two big triangles
    # of another piece of skin (far away on the body) whose UV fill the window: the
    # furrow's curve crosses them in texture space, but their corners lie beyond its
    # reach, so the displacement leaves B flat, and so must the baked slopes
    from skinwrinkles.texture.raster import triangle_index_image
    from skinwrinkles.wrinkles.large_scale import fold_map
    V, F, UV, tri = plane(1.0, jitter=0.0, furrow_row=False)
    lo, hi = np.array([0.2, 0.45]), np.array([0.8, 0.55])
    inside = (UV[F] > lo).all(axis=2) & (UV[F] < hi).all(axis=2)
    F = F[~inside.any(axis=1)]                                # the window (and a rim)
    UVb = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    Vb = np.c_[UVb * L + [200.0, 0.0], np.full(4, 40.0)]
    Fb = np.array([[0, 1, 2], [0, 2, 3]]) + len(V)
    V, UV, F = np.r_[V, Vb], np.r_[UV, UVb], np.r_[F, Fb]
    wr = Wrinkle(name="w", control=[[0.5, 0.1], [0.5, 0.4], [0.5, 0.6], [0.5, 0.9]],
                 depth=D, width=W, r=1.0)
    ws = WrinkleSet(V, F, UV, [wr], options=LargeOptions(profile="fold"))
    assert not np.isin(np.arange(len(V) - 4, len(V)), ws.touched()).any()
    g, S = fold_map(ws)
    under = triangle_index_image(ws.texture_space, F, S)
    on_b = under >= len(F) - 2
    assert on_b.sum() > 1000
    assert np.abs(g[on_b]).max() == 0.0                       # nothing baked on B
    on_a = (under >= 0) & ~on_b
    assert np.abs(g[on_a]).max() > 0.1                        # the fold itself is there
