"""One seam rule: every stage unwraps a triangle across u = 0 = 1 the same way."""

import numpy as np
from hypothesis import given, settings, strategies as st

from skinwrinkles.dynamics.shrinkage import _corner_edges
from skinwrinkles.export.exporter import unweld_seam
from skinwrinkles.mesh import geometry
from skinwrinkles.mesh.geometry import corner_uv, split_seam, unwrap_corners, wrap_du
from skinwrinkles.render.renderer import _split_seam
from skinwrinkles.texture import raster, space
from skinwrinkles.texture.space import TextureSpace
from skinwrinkles.wrinkles.refinement import _corner_uv

turn = st.floats(0.0, 1.0, exclude_max=True, allow_nan=False)
reach = st.floats(-0.2499, 0.2499, allow_nan=False)


def one_triangle(u):
    UV = np.c_[np.asarray(u, float), [0.1, 0.5, 0.9]]
    return UV, np.array([[0, 1, 2]])


def every_unwrapping(UV, F):
    """The corners as each stage unwraps them, (5, m, 3, 2)."""
    F2r, UV2r, _ = _split_seam(F, UV)
    _, F2e, UV2e, _ = unweld_seam(np.zeros((len(UV), 3)), F, UV, True)
    return [space.corner_uv(UV, F, True), raster.corner_uv(UV, F, True),
            _corner_uv(TextureSpace(UV, wrap_u=True), F), UV2r.astype(np.float64)[F2r], UV2e[F2e]]


@settings(max_examples=300, deadline=None)
@given(st.lists(turn, min_size=3, max_size=3))
def test_every_stage_unwraps_every_triangle_alike(u):
    UV, F = one_triangle(u)
    ref = corner_uv(UV, F, True)
    for k, C in enumerate(every_unwrapping(UV, F)):
        tol = 1e-7 if k == 3 else 0.0                     # the renderer's float32
        np.testing.assert_allclose(C, ref, rtol=0, atol=tol, err_msg=f"stage {k}")
    # the shrinkage operator's texture edges are this triangle's edges
    _, _, _, e2, e3 = _corner_edges(TextureSpace(UV, wrap_u=True), F)
    np.testing.assert_array_equal(e2, (np.roll(ref, -1, axis=1) - ref)[0])
    np.testing.assert_array_equal(e3, (np.roll(ref, -2, axis=1) - ref)[0])
    cu = ref[0, :, 0]
    # the same points of the circle, on the shortest arc that holds them
    np.testing.assert_allclose(wrap_du(cu - np.asarray(u)), 0.0, atol=1e-12)
    assert 0.0 <= cu.min() < 1.0
    s = np.sort(np.mod(u, 1.0))
    widest = max(s[1] - s[0], s[2] - s[1], s[0] + 1.0 - s[2])
    assert np.ptp(cu) <= 1.0 - widest + 1e-12
    assert np.ptp(cu) <= 2.0 / 3.0 + 1e-12


@settings(max_examples=300, deadline=None)
@given(turn, st.lists(reach, min_size=3, max_size=3))
def test_a_narrow_triangle_spans_less_than_half_a_turn_each_edge_the_short_way(u0, d):
    u = np.mod(u0 + np.asarray(d), 1.0)
    UV, F = one_triangle(u)
    cu = corner_uv(UV, F, True)[0, :, 0]
    assert np.ptp(cu) < 0.5
    for i, j in [(0, 1), (1, 2), (2, 0)]:
        np.testing.assert_allclose(cu[j] - cu[i], wrap_du(u[j] - u[i]), atol=1e-12)


def test_a_wide_triangle_takes_the_shortest_arc():
    # gaps 0.375, 0.375, 0.25 (exact in binary): a tie, cut at the first gap, after 0
    np.testing.assert_array_equal(unwrap_corners(np.array([[0.375, 0.0, 0.75]])),
                                  [[0.375, 1.0, 0.75]])
    # gaps 0.3, 0.32, 0.38: the widest is across u = 1 = 0, so nothing moves (span 0.62)
    np.testing.assert_array_equal(unwrap_corners(np.array([[0.62, 0.0, 0.3]])),
                                  [[0.62, 0.0, 0.3]])
    # the old renderer rule (span > 1/2: corners below 1/2 move) would have moved 0 and 0.3


def test_split_seam_copies_only_moved_corners_and_keeps_the_others():
    UV = np.array([[0.95, 0.0], [0.05, 0.0], [0.5, 1.0], [0.97, 1.0]])
    F = np.array([[0, 1, 3], [0, 2, 1]])
    F2, UV2, vmap = split_seam(F, UV)
    np.testing.assert_array_equal(vmap[:4], np.arange(4))
    np.testing.assert_allclose(UV2[F2], corner_uv(UV, F, True))
    assert len(vmap) == 5 and vmap[4] == 1                  # vertex 1 once more, at u 1.05
    assert geometry.split_seam(F, UV, False)[1].shape == UV.shape


def _split_sheet(n=8, size=40.0):
    """A flat n x n grid split down x = size / 2 (its middle column of vertices doubled, the
    right half using the copies), with continuous UVs: a mesh split at a UV seam."""
    from conftest import grid
    V, F = grid(n, size)
    UV = V[:, :2] / size
    mid = np.flatnonzero(np.isclose(V[:, 0], size / 2))
    copy = np.arange(len(V))
    copy[mid] = len(V) + np.arange(len(mid))
    right = V[F].mean(axis=1)[:, 0] > size / 2
    F2 = F.copy()
    F2[right] = copy[F[right]]
    return np.r_[V, V[mid]], F2, np.r_[UV, UV[mid]]


def test_refinement_splits_both_sides_of_a_uv_seam_alike():
    """A wrinkle whose band reaches a UV seam from one side: the seam's edges are split on
    both sides (twins), so the welded surface has no T-junction and no gap."""
    from skinwrinkles.wrinkles import refinement
    from skinwrinkles.wrinkles.large_scale import LargeOptions, Wrinkle
    V, F, UV = _split_sheet()
    w = Wrinkle(control=[[0.42, 0.1], [0.42, 0.4], [0.42, 0.6], [0.42, 0.9]], depth=0.5,
                width=1.0)
    opt = LargeOptions(wrinkles=[w], refine=True, band=3.0, refine_fraction=0.25)

    def welded_t_junctions(V2, F2):
        Vw, inv = np.unique(V2, axis=0, return_inverse=True)
        return refinement.t_junctions(Vw, inv.reshape(-1)[F2])

    V2, F2, UV2, _ = refinement.refine_mesh(V, F, UV, [w], opt)
    assert len(F2) > len(F)
    assert welded_t_junctions(V2, F2) == 0
    # without the seam rule the one-sided split leaves T-junctions (the cracks of issue 12)
    orig = refinement._seam_ids
    try:
        refinement._seam_ids = lambda V: None
        V3, F3, _, _ = refinement.refine_mesh(V, F, UV, [w], opt)
    finally:
        refinement._seam_ids = orig
    assert welded_t_junctions(V3, F3) > 0
