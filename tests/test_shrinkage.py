"""Shrinkage (Equation 4): squeeze, stretch, rest and rigid motion, anisotropy."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation

from skinwrinkles.dynamics.shrinkage import ShrinkageOperator, shrinkage, shrinkage_map


def grid(nx=9, ny=7, diag="alt"):
    """A flat patch: a regular grid in the unit square, uv = xy, triangulated."""
    xs, ys = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, ny))
    uv = np.c_[xs.ravel(), ys.ravel()].astype(np.float64)
    F = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a, b, c, d = j * nx + i, j * nx + i + 1, (j + 1) * nx + i, (j + 1) * nx + i + 1
            if diag == "alt" and (i + j) % 2:
                F += [[a, b, c], [b, d, c]]
            else:
                F += [[a, b, d], [a, d, c]]
    return uv, np.array(F, dtype=np.int64)


def random_patch(seed=0, n=80):
    rng = np.random.default_rng(seed)
    pts = np.r_[rng.random((n, 2)), [[0, 0], [1, 0], [0, 1], [1, 1]]]
    tri = Delaunay(pts)
    return pts.astype(np.float64), tri.simplices.astype(np.int64)


def flat(uv, scale=(1.0, 1.0)):
    return np.c_[uv * np.asarray(scale) * 30.0, np.zeros(len(uv))]  # 30 mm patch


@pytest.mark.parametrize("diag", ["alt", "same"])
@pytest.mark.parametrize("k", [0.5, 0.8, 0.95])
def test_uniform_squeeze_across_wrinkle(diag, k):
    uv, F = grid(diag=diag)
    rest = flat(uv)
    d = np.tile([1.0, 0.0], (len(uv), 1))            # wrinkles run along u
    s = shrinkage(uv, F, rest, flat(uv, (1.0, k)), d)  # squeezed across them (v)
    np.testing.assert_allclose(s, 1 - k, atol=1e-9)
    # the same squeeze along the wrinkles' own direction leaves them alone
    s_along = shrinkage(uv, F, rest, flat(uv, (k, 1.0)), d)
    np.testing.assert_allclose(s_along, 0.0, atol=1e-9)


def test_squeeze_vertical_wrinkles():
    uv, F = grid()
    d = np.tile([0.0, 2.0], (len(uv), 1))            # not unit: only the direction counts
    s = shrinkage(uv, F, flat(uv), flat(uv, (0.7, 1.0)), d)
    np.testing.assert_allclose(s, 0.3, atol=1e-9)


def test_stretch_is_negative():
    uv, F = grid()
    d = np.tile([1.0, 0.0], (len(uv), 1))
    s = shrinkage(uv, F, flat(uv), flat(uv, (1.0, 1.25)), d)
    np.testing.assert_allclose(s, 1 - 1.25, atol=1e-9)
    assert np.all(s < 0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_isotropic_scale_exact_on_any_mesh(seed):
    uv, F = random_patch(seed)
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(len(uv), 2))
    s = shrinkage(uv, F, flat(uv), flat(uv, (0.6, 0.6)), d)
    op = ShrinkageOperator(uv, F, d)
    has = op.valid.any(axis=1)
    assert has.mean() > 0.9
    np.testing.assert_allclose(s[has], 0.4, atol=1e-9)
    np.testing.assert_array_equal(s[~has], 0.0)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.3, 0.99))
def test_anisotropic_squeeze_bounded(seed, k):
    """On an irregular mesh the edge-scaling model is approximate but bounded:
    every edge shrinks by a factor in [k, 1], so 0 <= s <= 1 - k."""
    uv, F = random_patch(seed % 5)
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(len(uv), 2))
    s = shrinkage(uv, F, flat(uv), flat(uv, (1.0, k)), d)
    assert np.all(s >= -1e-12) and np.all(s <= 1 - k + 1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_rest_and_rigid_motion_give_zero(seed):
    uv, F = random_patch(seed % 7)
    rng = np.random.default_rng(seed)
    rest = np.c_[uv * 40.0, 3.0 * np.sin(uv[:, 0] * 4)]   # a curved patch
    d = rng.normal(size=(len(uv), 2))
    op = ShrinkageOperator(uv, F, d, rest=rest)
    np.testing.assert_allclose(op(rest), 0.0, atol=1e-12)
    R = Rotation.random(random_state=seed).as_matrix()
    moved = rest @ R.T + rng.normal(size=3) * 100
    np.testing.assert_allclose(op(moved), 0.0, atol=1e-9)


def test_anisotropy_same_vertex_two_directions():
    """Shrinkage depends on the wrinkle direction (the paper's anisotropy)."""
    uv, F = grid()
    squeezed = flat(uv, (1.0, 0.8))
    n = len(uv)
    s_u = shrinkage(uv, F, flat(uv), squeezed, np.tile([1.0, 0.0], (n, 1)))
    s_v = shrinkage(uv, F, flat(uv), squeezed, np.tile([0.0, 1.0], (n, 1)))
    np.testing.assert_allclose(s_u, 0.2, atol=1e-9)
    np.testing.assert_allclose(s_v, 0.0, atol=1e-9)


def test_zero_direction_gives_zero_and_boundary_one_sided():
    uv, F = grid()
    d = np.tile([1.0, 0.0], (len(uv), 1))
    d[5] = 0.0
    op = ShrinkageOperator(uv, F, d, rest=flat(uv))
    s = op(flat(uv, (1.0, 0.5)))
    assert s[5] == 0.0
    assert not op.valid[5].any()
    bottom = np.flatnonzero(uv[:, 1] == 0)
    bottom = bottom[bottom != 5]
    assert np.all(op.valid[bottom, 0]) and not np.any(op.valid[bottom, 1])
    np.testing.assert_allclose(s[bottom], 0.5, atol=1e-9)


def test_vertex_subset_matches_full():
    uv, F = random_patch(3)
    rng = np.random.default_rng(3)
    d = rng.normal(size=(len(uv), 2))
    rest = flat(uv)
    deformed = rest + rng.normal(scale=0.3, size=rest.shape)
    full = shrinkage(uv, F, rest, deformed, d)
    ids = np.array([4, 10, 11, 50])
    sub = ShrinkageOperator(uv, F, d[ids], vertices=ids, rest=rest)(deformed)
    np.testing.assert_allclose(sub, full[ids], atol=1e-14)


def test_wrap_u_across_seam():
    """A cylinder mapped with periodic u: squeezing along the axis is measured across the seam."""
    nu, nv = 12, 6
    u = np.arange(nu) / nu
    v = np.linspace(0, 1, nv)
    U, Vv = np.meshgrid(u, v)
    uv = np.c_[U.ravel(), Vv.ravel()]
    F = []
    for j in range(nv - 1):
        for i in range(nu):
            a, b = j * nu + i, j * nu + (i + 1) % nu
            c, d = (j + 1) * nu + i, (j + 1) * nu + (i + 1) % nu
            F += [[a, b, d], [a, d, c]]
    F = np.array(F)

    def cyl(h=1.0, rad=1.0):
        th = 2 * np.pi * uv[:, 0]
        return np.c_[10 * rad * np.cos(th), 10 * rad * np.sin(th), 20 * h * uv[:, 1]]

    d = np.tile([0.0, 1.0], (len(uv), 1))        # wrinkles along the axis: dp runs round
    s = shrinkage(uv, F, cyl(), cyl(rad=0.9), d, wrap_u=True)
    np.testing.assert_allclose(s, 0.1, atol=1e-9)    # every vertex, seam included
    op = ShrinkageOperator(uv, F, d, wrap_u=True)
    assert op.valid.all()


def test_shrinkage_map_interpolates():
    uv, F = grid()
    s = uv[:, 0].copy()                              # linear in u: interpolation is exact
    img = shrinkage_map(uv, F, s, 32)
    assert img.shape == (32, 32)
    cols = (np.arange(32) + 0.5) / 32
    inside = ~np.isnan(img)
    assert inside.mean() > 0.9
    err = np.abs(img - cols[None, :])[inside]
    assert err.max() < 1e-6


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.01, 3.0))
def test_any_deformation_gives_finite_s_at_most_one(seed, amount):
    uv, F = random_patch(seed % 5)
    rng = np.random.default_rng(seed)
    rest = flat(uv)
    deformed = rest + rng.normal(scale=amount, size=rest.shape)
    deformed[rng.integers(len(uv))] = deformed[F[0, 0]]       # collapse an edge or two
    s = shrinkage(uv, F, rest, deformed, rng.normal(size=(len(uv), 2)))
    assert np.all(np.isfinite(s)) and np.all(s <= 1.0 + 1e-12)
