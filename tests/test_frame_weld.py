"""The seam welding inside the per-frame update (issue 17.2): a mesh split at its UV seams
gets one surface each frame, with the bits the session's wrapper around the updater gave."""

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp

from skinwrinkles.dynamics.frame import FrameUpdater
from strip_charts import strip


class _SeamWeldedBefore:
    """A frozen copy of ``session.runtime._SeamWelded`` (commit 0403375), the reference."""

    def __init__(self, inner, V_rest):
        self._inner = inner
        _, inv, cnt = np.unique(np.asarray(V_rest, dtype=np.float64), axis=0,
                                return_inverse=True, return_counts=True)
        inv = inv.reshape(-1)
        self._ids = np.flatnonzero(cnt[inv] > 1)
        self._group = np.unique(inv[self._ids], return_inverse=True)[1].reshape(-1)
        self._k = int(self._group.max()) + 1 if len(self._ids) else 0
        self._cnt = np.bincount(self._group, minlength=self._k).astype(np.float64)
        self._avg = sp.csr_matrix(
            (1.0 / self._cnt[self._group], (self._group, np.arange(len(self._ids)))),
            shape=(self._k, len(self._ids)))

    def _mean(self, X):
        return (self._avg @ X[self._ids])[self._group]

    def update(self, V_deformed, *args, **kwargs):
        st = self._inner.update(V_deformed, *args, **kwargs)
        if len(self._ids):
            V, N = np.asarray(st.V), np.asarray(st.N)
            V[self._ids] = self._mean(V)
            m = self._mean(N)
            N[self._ids] = m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-300)
            st.V, st.N = V, N
        return st


def split_strip():
    """The two-chart strip, its weld, a large wrinkle across the seam and a posed frame."""
    V, F, UV, weld, R = strip(n=10)
    rng = np.random.default_rng(3)
    sel = np.flatnonzero(np.abs(V[:, 1] - 5.0) < 2.5)
    l = np.abs(V[sel, 1] - 5.0)
    ws = SimpleNamespace(ids=[sel], profile=[0.4 * (l - 1.0) * np.exp(-l)],
                         tangent=[np.tile([1.0, 0.0], (len(sel), 1))],
                         wrinkles=[SimpleNamespace(r=0.3)])
    fields = [np.tile([1.0, 0.0], (len(V), 1)), np.tile([0.0, 1.0], (len(V), 1))]
    # the same motion for both copies of a seam point (a function of the rest position)
    Vd = V * [0.8, 1.0, 1.0] + 0.3 * np.sin(V[:, [1, 0, 0]] * [0.7, 0.5, 0.9])
    Vd[:, 2] += rng.normal(scale=1e-3, size=len(V))          # and a crack to close
    return V, F, UV, weld, ws, fields, Vd


@pytest.mark.parametrize("threads", [1, 2])
def test_weld_in_the_updater_gives_the_wrappers_bits(threads):
    V, F, UV, weld, ws, fields, Vd = split_strip()
    args = (V, F, UV, False, fields, 0.5, ws)
    ref = _SeamWeldedBefore(FrameUpdater(*args, threads=threads), V).update(Vd)
    up = FrameUpdater(*args, threads=threads, weld=True)
    st = up.update(Vd)
    for k in ("V", "N", "s_fine"):
        np.testing.assert_array_equal(getattr(st, k), getattr(ref, k))
    assert "seam weld" in st.timings
    # reused arrays (``out``) and the welded-vertex array give the same bits
    again = up.update(Vd + 0.0, out=st)
    assert again is st
    np.testing.assert_array_equal(again.V, ref.V)
    np.testing.assert_array_equal(again.N, ref.N)
    by_ids = FrameUpdater(*args, threads=threads, weld=weld).update(Vd)
    np.testing.assert_array_equal(by_ids.V, ref.V)
    np.testing.assert_array_equal(by_ids.N, ref.N)


def test_welded_copies_share_one_position_and_one_normal():
    V, F, UV, weld, ws, fields, Vd = split_strip()
    plain = FrameUpdater(V, F, UV, False, fields, 0.5, ws).update(Vd)
    st = FrameUpdater(V, F, UV, False, fields, 0.5, ws, weld=weld).update(Vd)
    seam = [np.flatnonzero(weld == w) for w in np.unique(weld)]
    seam = [g for g in seam if len(g) > 1]
    assert len(seam) == 11
    for g in seam:
        assert np.ptp(st.V[g], axis=0).max() == 0.0 and np.ptp(st.N[g], axis=0).max() == 0.0
        np.testing.assert_allclose(st.V[g[0]], plain.V[g].mean(axis=0), atol=1e-12)
    assert np.ptp(plain.V[seam[0]], axis=0).max() > 0          # unwelded: a crack
    others = np.setdiff1d(np.arange(len(V)), np.concatenate(seam))
    np.testing.assert_array_equal(st.V[others], plain.V[others])
    np.testing.assert_allclose(np.linalg.norm(st.N, axis=1), 1.0, atol=1e-12)


def test_nothing_to_weld_and_bad_weld():
    V, F, UV, weld, ws, fields, Vd = split_strip()
    up = FrameUpdater(V, F, UV, False, fields, 0.5, ws, weld=np.arange(len(V)))
    assert "seam weld" not in up.update(Vd).timings           # no two copies: no stage
    with pytest.raises(ValueError, match="weld"):
        FrameUpdater(V, F, UV, False, fields, 0.5, ws, weld=np.zeros(3, np.int64))
