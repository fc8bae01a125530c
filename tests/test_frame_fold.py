"""The fold normals' per-frame kernel (issue 17.2): blocks of touched vertices, the same
normals as the plain formula ``N = normalize(n - J (J^T J)^-1 dD/duv)`` to 1e-12."""

import numpy as np
import pytest

from skinwrinkles.wrinkles.large_scale import (FoldNormals, LargeOptions, Wrinkle, WrinkleSet,
                                               vertex_normals)
from test_fold_smooth import plane


def two_folds():
    """Two crossing folds on a jittered plane (one-rings of many sizes; the touched
    vertices not a whole number of blocks) and a deformed, sheared frame."""
    V, F, UV, _ = plane(0.4, seed=3)
    ws = WrinkleSet(V, F, UV, [
        Wrinkle(name="a", control=[[0.5, 0.1], [0.5, 0.4], [0.52, 0.6], [0.5, 0.9]],
                depth=0.5, width=1.0, r=1.0),
        Wrinkle(name="b", control=[[0.1, 0.45], [0.4, 0.5], [0.6, 0.52], [0.9, 0.5]],
                depth=0.3, width=0.8, r=0.5)], options=LargeOptions(profile="fold"))
    Vt = V * [0.85, 1.05, 1.0] + 0.4 * np.sin(V[:, [1, 0, 0]] * [0.2, 0.3, 0.1])
    return V, F, ws, Vt


def plain(fn, V, a, base=None):
    """FoldNormals.apply by its formula in numpy (rows: the touched vertices)."""
    Ju, Jv = fn._Cu @ V, fn._Cv @ V
    n = np.cross(Ju, Jv) * fn._sign[:, None] if base is None else base[fn.touched]
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    g = fn.gradient_uv(per_query=a)
    G = np.stack([np.c_[(Ju * Ju).sum(1), (Ju * Jv).sum(1)],
                  np.c_[(Ju * Jv).sum(1), (Jv * Jv).sum(1)]], axis=1)
    c = np.linalg.solve(G, g[:, :, None])[:, :, 0]
    m = n - c[:, :1] * Ju - c[:, 1:] * Jv
    size = np.hypot(fn._qdu, fn._qdv)
    amp = (np.bincount(fn._qrow, a * size, minlength=len(fn.touched))
           / np.bincount(fn._qrow, size, minlength=len(fn.touched)))
    return m / np.linalg.norm(m, axis=1, keepdims=True), n, amp


@pytest.mark.parametrize("with_base", [False, True])
def test_the_block_kernel_is_the_formula(with_base):
    V, F, ws, Vt = two_folds()
    fn = FoldNormals(ws, V, F)
    t = fn.touched
    assert len(t) % 128 and len(np.unique(np.diff(fn._Cu.indptr))) >= 4
    a = np.random.default_rng(1).uniform(0.2, 1.0, len(fn._qrow))   # M per query
    base = vertex_normals(Vt, F) if with_base else None
    N, B, A = np.zeros((len(V), 3)), np.zeros((len(V), 3)), np.zeros(len(V))
    out = fn.apply(Vt, per_query=a, N=N, base=base, base_out=B, amplitude_out=A)
    want, n, amp = plain(fn, Vt, a, base)
    np.testing.assert_allclose(out[t], want, atol=1e-12)
    np.testing.assert_allclose(B[t], n, atol=1e-12)
    np.testing.assert_allclose(A[t], amp, atol=1e-12)
    free = np.setdiff1d(np.arange(len(V)), t)
    assert not N[free].any() and not B[free].any() and not A[free].any()
    # the blocks in parallel: the same bits
    N2, B2, A2 = np.zeros_like(N), np.zeros_like(B), np.zeros_like(A)
    fn.apply(Vt, per_query=a, N=N2, base=base, base_out=B2, amplitude_out=A2, parallel=True)
    for x, y in ((N, N2), (B, B2), (A, A2)):
        np.testing.assert_array_equal(x, y)


def test_amplitudes_per_wrinkle_and_the_new_array():
    V, F, ws, Vt = two_folds()
    fn = FoldNormals(ws, V, F)
    b = fn._bounds
    a = np.r_[np.full(b[1] - b[0], 0.7), np.full(b[2] - b[1], 0.2)]
    got = fn.apply(Vt, amplitude=[0.7, 0.2])
    np.testing.assert_array_equal(got, fn.apply(Vt, per_query=a))
    np.testing.assert_allclose(got[fn.touched], plain(fn, Vt, a)[0], atol=1e-12)
    with pytest.raises(ValueError, match="per_query"):
        fn.apply(Vt, per_query=a[:-1])


@pytest.mark.parametrize("reuse", [False, True])
def test_two_threads_give_the_serial_bits_with_fold_normals(reuse):
    """threads=2 (two tasks side by side: every query and the fold normals beside the
    large queries again, the displacement and the facet normals) is the serial frame."""
    from skinwrinkles.dynamics.frame import FrameUpdater
    V, F, ws, Vt = two_folds()
    rng = np.random.default_rng(4)
    fields = [rng.normal(size=(len(V), 2)), rng.normal(size=(len(V), 2))]
    one = FrameUpdater(V, F, ws.UV, fields=fields, wrinkles=ws)
    two = FrameUpdater(V, F, ws.UV, fields=fields, wrinkles=ws, threads=2)
    a = one.update(Vt)
    b = two.update(V)
    b = two.update(Vt, out=b if reuse else None)
    assert a.fold is not None and np.abs(a.fold[1]).max() > 0
    assert not np.array_equal(a.N, a.fold[0])               # the folds tilt the normals
    for k in ("V", "N", "s_fine", "m_fine"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    for x, y in zip(a.fold + tuple(a.s_large + a.large_amplitude),
                    b.fold + tuple(b.s_large + b.large_amplitude)):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("threads", [1, 2])
def test_folds_per_pixel_skip_only_the_fold_normals(threads):
    """update(folds_per_pixel=True): the same positions, shrinkage and amplitudes; N the
    facet normals where no fold touches and the undisplaced normals where one does."""
    from skinwrinkles.dynamics.frame import FrameUpdater
    from skinwrinkles.mesh.geometry import vertex_normals as vn
    V, F, ws, Vt = two_folds()
    up = FrameUpdater(V, F, ws.UV, wrinkles=ws, threads=threads)
    full = up.update(Vt)
    pp = up.update(Vt, folds_per_pixel=True)
    t = up._fold.touched
    free = np.setdiff1d(np.arange(len(V)), t)
    for k in ("V", "s_fine"):
        np.testing.assert_array_equal(getattr(full, k), getattr(pp, k))
    np.testing.assert_array_equal(pp.N[free], full.N[free])
    assert pp.fold[0] is pp.N
    np.testing.assert_allclose(pp.fold[1], full.fold[1], rtol=0, atol=1e-15)
    assert np.abs(pp.fold[1][t]).max() > 0.1
    # at the touched vertices: the undisplaced mesh's area-weighted normals
    np.testing.assert_allclose(pp.N[t], vn(Vt, F)[t], atol=1e-12)
    # close to the fold kernel's undisplaced normal (J_u x J_v), which the vertex path tilts
    assert np.einsum("ij,ij->i", pp.N[t], full.fold[0][t]).min() > 0.99
    # a state reused across the two modes keeps them apart
    again = up.update(Vt, out=pp)
    for k in ("V", "N"):
        np.testing.assert_array_equal(getattr(again, k), getattr(full, k))
    np.testing.assert_array_equal(again.fold[0], full.fold[0])
    assert again.fold[0] is not again.N
