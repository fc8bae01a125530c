"""Adaptive refinement around large-scale wrinkles: conforming, exact for linear data."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skinwrinkles.core.errors import ResourceError
from skinwrinkles.wrinkles.large_scale import LargeOptions, Wrinkle, WrinkleSet, bezier_points, \
    control_points
from skinwrinkles.wrinkles.refinement import RefineReport, _edges, refine_mesh, t_junctions

from test_large_wrinkles import cylinder, patch, straight


def min_angles(V, F):
    P = V[F]
    out = []
    for k in range(3):
        u = P[:, (k + 1) % 3] - P[:, k]
        v = P[:, (k + 2) % 3] - P[:, k]
        c = (u * v).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        out.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
    return np.min(out, axis=0)


def random_wrinkles(rng, k=2):
    return [Wrinkle(name=f"w{i}", control=rng.uniform(0.1, 0.9, (4, 2)).tolist(),
                    depth=float(rng.uniform(0.3, 1.0)), width=float(rng.uniform(0.8, 1.5)))
            for i in range(k)]


def check_conforming(V, F, V0, F0):
    """No T-junction, a manifold patch with the same boundary length, area and Euler
    characteristic, every triangle facing the same way as before."""
    assert t_junctions(V, F) == 0
    E, FE = _edges(F)
    count = np.bincount(FE.ravel(), minlength=len(E))
    assert count.max() <= 2
    E0, FE0 = _edges(F0)
    count0 = np.bincount(FE0.ravel(), minlength=len(E0))
    blen = lambda V, E, c: np.linalg.norm(V[E[c == 1, 0]] - V[E[c == 1, 1]], axis=1).sum()
    assert blen(V, E, count) == pytest.approx(blen(V0, E0, count0))
    assert len(V) - len(E) + len(F) == len(V0) - len(E0) + len(F0)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n0 = np.cross(V0[F0[:, 1]] - V0[F0[:, 0]], V0[F0[:, 2]] - V0[F0[:, 0]])
    assert 0.5 * np.linalg.norm(n, axis=1).sum() == pytest.approx(
        0.5 * np.linalg.norm(n0, axis=1).sum())
    assert np.all(np.linalg.norm(n, axis=1) > 0)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_refinement_is_conforming_and_exact_for_linear_data(seed):
    rng = np.random.default_rng(seed)
    V, F, UV = patch(8, 30.0)
    V = V + np.c_[np.zeros((len(V), 2)), rng.uniform(-1, 1, len(V))]   # not flat
    wrs = random_wrinkles(rng)
    A = rng.normal(size=(3, 4))
    b = rng.normal(size=4)
    lin = V @ A + b                                   # linear data, 4 channels
    weights = rng.dirichlet(np.ones(5), size=len(V))  # skin weights, rows sum to 1
    rep = RefineReport()
    # curved = 0: the new vertices stay on the input triangles (curving is tested below)
    V2, F2, UV2, at = refine_mesh(V, F, UV, wrs, LargeOptions(refine_fraction=0.6, curved=0.0),
                                  attributes={"lin": lin, "weights": weights}, report=rep)
    assert len(F2) > len(F) and rep.triangles_after == len(F2)
    check_conforming(V2, F2, V, F)
    # old vertices keep their indices and values
    assert np.array_equal(V2[:len(V)], V) and np.array_equal(UV2[:len(V)], UV)
    assert np.array_equal(at["weights"][:len(V)], weights)
    # interpolation is exact for linear data, UVs included (the map is linear here)
    assert np.allclose(at["lin"], V2 @ A + b, atol=1e-10)
    assert np.allclose(UV2 * 30.0, V2[:, :2], atol=1e-10)
    assert np.allclose(at["weights"].sum(1), 1.0, atol=1e-12)
    assert at["weights"].min() >= 0
    # longest-edge bisection keeps the angles bounded (the patch starts at 45 degrees);
    # snapping onto the furrows may halve a triangle's smallest angle, no more
    assert min_angles(V2, F2).min() > 0.4 * min_angles(V, F).min()
    V3, F3, _, _ = refine_mesh(V, F, UV, wrs, LargeOptions(refine_fraction=0.6, snap=0.0,
                                                            curved=0.0))
    assert min_angles(V3, F3).min() > 0.5 * min_angles(V, F).min()


def test_edges_in_the_bands_are_short_enough():
    V, F, UV = patch(10, 40.0)                     # 4 mm edges
    wr = Wrinkle(control=[[0.1, 0.3], [0.4, 0.9], [0.6, 0.1], [0.9, 0.6]], depth=1.0,
                 width=1.0, taper=0.0)
    opts = LargeOptions(band=4.0, refine_fraction=0.5, refine_grading=0.0, snap=0.0)
    V2, F2, UV2, _ = refine_mesh(V, F, UV, [wr], opts)
    # every triangle within the band beside the curve (the ends are abrupt here) has
    # all edges <= 0.5 mm
    B = bezier_points(control_points(wr), np.linspace(0, 1, 3001)) * 40.0
    from scipy.spatial import cKDTree
    tree = cKDTree(B)
    centroids = V2[F2].mean(1)[:, :2]
    el = np.linalg.norm(V2[F2] - V2[F2[:, [1, 2, 0]]], axis=2)
    dist, nearest = tree.query(centroids)
    near = (dist < opts.band * wr.width) & (nearest > 0) & (nearest < len(B) - 1)
    assert near.sum() > 100
    assert el[near].max() <= 0.5 + 1e-9
    # graded (the default): fine within 2 w, coarser further out, fewer triangles;
    # snapping onto the furrow (the default) stretches an edge by at most 2 * snap
    graded = LargeOptions(band=4.0, refine_fraction=0.5)
    V3, F3, _, _ = refine_mesh(V, F, UV, [wr], graded)
    assert len(F3) < len(F2)
    dist3, nearest3 = tree.query(V3[F3].mean(1)[:, :2])
    el3 = np.linalg.norm(V3[F3] - V3[F3[:, [1, 2, 0]]], axis=2)
    near3 = (dist3 < 2 * wr.width) & (nearest3 > 0) & (nearest3 < len(B) - 1)
    assert el3[near3].max() <= 0.5 * (1 + 2 * graded.snap) + 1e-9
    # far from the wrinkle the mesh is left coarse
    far = tree.query(centroids)[0] > opts.band * wr.width + 10.0
    assert far.any() and el[far].max() > 3.9
    # and the displaced refined mesh shows the furrow: the lowest vertex is at -d
    d = WrinkleSet(V2, F2, UV2, [wr], opts).displacement()
    assert d.min() == pytest.approx(-1.0, abs=0.05)
    assert np.all(d[:len(V)][tree.query(V[:, :2])[0] > 4.0] == 0)


def test_cylinder_seam_uvs_follow_the_surface():
    V, F, UV = cylinder(24, 6, 8.0, 30.0)          # coarse: 2.1 mm round, 5 mm up
    wr = Wrinkle(control=[[0.85, 0.45], [0.95, 0.55], [0.05, 0.45], [0.15, 0.55]],
                 depth=0.5, width=0.8)
    V2, F2, UV2, _ = refine_mesh(V, F, UV, [wr], LargeOptions(band=3.0), wrap_u=True)
    assert len(V2) > len(V)
    assert t_junctions(V2, F2) == 0
    assert np.all((UV2[:, 0] >= 0) & (UV2[:, 0] < 1))
    # after one level every new vertex is the midpoint of a chord of the circle: its
    # angle is the mean angle of the ends, which must be its u (mod 1), also on the
    # edges across the seam (where the naive mean of u would be half a turn off)
    # (curved = 0: the chord midpoints themselves, before curving moves them outwards)
    V1, F1, UV1, _ = refine_mesh(V, F, UV, [wr], LargeOptions(band=3.0, curved=0.0),
                                 wrap_u=True, max_levels=1)
    new = slice(len(V), None)
    ang = np.mod(np.arctan2(V1[new, 1], V1[new, 0]) / (2 * np.pi), 1.0)
    du = np.abs(ang - UV1[new, 0])
    assert np.minimum(du, 1 - du).max() < 1e-9
    assert np.allclose(UV1[new, 1] * 30.0, V1[new, 2])
    assert np.any(np.minimum(UV1[new, 0], 1 - UV1[new, 0]) < 0.5 / 24)
    # refined on both sides of the seam
    fine = np.linalg.norm(V2[F2[:, 0]] - V2[F2[:, 1]], axis=1) < 0.5
    cu = UV2[F2[fine]].mean(1)[:, 0]
    assert (cu < 0.1).any() and (cu > 0.9).any()


def test_refinement_refuses_beyond_max_triangles():
    V, F, UV = patch(10, 40.0)
    wr = straight(0.1, 0.5, 0.9, 0.5, depth=1.0, width=1.0)
    with pytest.raises(ResourceError, match="max_triangles"):
        refine_mesh(V, F, UV, [wr], LargeOptions(max_triangles=1000))


def test_no_refinement_when_off_or_without_wrinkles():
    V, F, UV = patch(10, 40.0)
    wr = straight(0.1, 0.5, 0.9, 0.5, depth=1.0, width=1.0)
    for args in (([wr], LargeOptions(refine=False)), ([], LargeOptions())):
        V2, F2, UV2, at = refine_mesh(V, F, UV, *args, attributes={"x": V[:, 0]})
        assert np.array_equal(V2, V) and np.array_equal(F2, F) and np.array_equal(at["x"], V[:, 0])


def test_attribute_rows_must_match():
    V, F, UV = patch(4, 10.0)
    with pytest.raises(ValueError, match="rows"):
        refine_mesh(V, F, UV, [], attributes={"x": np.zeros(3)})


def test_snapping_puts_new_vertices_on_the_furrow():
    V, F, UV = patch(10, 40.0)
    wr = straight(0.05, 0.4321, 0.95, 0.5123, depth=1.0, width=1.0)
    counts = {}
    for snap in (0.0, 0.35):
        rep = RefineReport()
        V2, F2, UV2, _ = refine_mesh(V, F, UV, [wr], LargeOptions(snap=snap), report=rep)
        f = WrinkleSet(V2, F2, UV2, [wr]).fields[0]
        counts[snap] = int(np.sum(f.distance < 1e-9))
        assert rep.snapped == (0 if snap == 0 else counts[snap])
        assert t_junctions(V2, F2) == 0
        assert np.allclose(UV2 * 40.0, V2[:, :2], atol=1e-10)   # still on the surface
    # a chain of vertices along the whole furrow (36 mm long, edges about 0.5 mm)
    assert counts[0.0] <= 2 and counts[0.35] > 40


def _sphere_cap(n=6, radius=20.0):
    """A coarse spherical cap (radius mm) over a grid, with its planar texture map."""
    V, F, UV = patch(n, 20.0)
    xy = V[:, :2] - 10.0
    z = np.sqrt(radius ** 2 - (xy ** 2).sum(1)) - radius
    return np.c_[V[:, :2], z], F, UV


def test_curved_refinement_follows_the_smooth_surface_and_keeps_flat_input_flat():
    wr = [Wrinkle(name="w", control=[[0.2, 0.5], [0.4, 0.5], [0.6, 0.5], [0.8, 0.5]],
                  depth=0.5, width=1.0)]
    V, F, UV = _sphere_cap()
    centre = np.array([10.0, 10.0, -20.0])
    flat = refine_mesh(V, F, UV, wr, LargeOptions(curved=0.0))[0]
    curved, F2, UV2, _ = refine_mesh(V, F, UV, wr, LargeOptions(curved=0.75))
    new = np.arange(len(V), len(curved))
    err = lambda X: np.abs(np.linalg.norm(X[new] - centre, axis=1) - 20.0)
    assert np.array_equal(curved[:len(V)], V)
    assert err(curved).mean() < 0.6 * err(flat).mean()       # much closer to the sphere
    assert t_junctions(curved, F2) == 0
    # on a flat patch nothing moves: linear data stays exact
    Vp, Fp, UVp = patch(8, 30.0)
    lin = Vp @ np.array([[1.0, 2.0], [0.5, -1.0], [3.0, 0.0]])
    V2, _, _, at = refine_mesh(Vp, Fp, UVp, wr, LargeOptions(curved=1.0), attributes={"lin": lin})
    assert np.allclose(at["lin"], V2 @ np.array([[1.0, 2.0], [0.5, -1.0], [3.0, 0.0]]), atol=1e-10)
