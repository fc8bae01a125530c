"""The per-frame update as it was before the fused serial kernels (for bench_frame.py).

A frozen copy of ``dynamics/frame.py``'s ``FrameUpdater`` and ``motion/skeleton.py``'s
``skin`` and forward kinematics at the commit before, so the benchmark measures old
and new in the same run (on a busy machine only a ratio measured together means
anything) and checks that they agree.
"""
# flake8: noqa
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import scipy.sparse as sp
from numba import njit, prange
from scipy.spatial.transform import Rotation

from skinwrinkles.dynamics.modulation import R_FINE_DEFAULT
from skinwrinkles.dynamics.shrinkage import ShrinkageOperator
from skinwrinkles.texture.uv import as_texture_space


def skinning_matrices_before(sk, rotations=None):
    """``Skeleton.skinning_matrices`` as it was (scipy Euler angles, a Python loop)."""
    return _global_before(sk, rotations) @ sk.rest_inv


def _global_before(sk, rotations):
        rotations = rotations or {}
        sk.check(rotations)
        k = len(sk.names)
        local = np.tile(np.eye(4), (k, 1, 1))
        if rotations:
            ids = np.array([sk.index[b] for b in rotations])
            ang = np.array([rotations[b] for b in rotations], dtype=np.float64)
            local[ids, :3, :3] = Rotation.from_euler("XYZ", ang, degrees=True).as_matrix()
        G = np.empty((k, 4, 4))
        for i in sk.order:
            p = sk.parents[i]
            base = sk.local_rest[i] if p < 0 else G[p] @ sk.local_rest[i]
            G[i] = base @ local[i]
        return G



# ----------------------------------------------------------------------------- kernels
# Compiled loops for the per-frame work; each has a plain-numpy twin
# (ShrinkageOperator.__call__, modulation, NormalOperator) that the tests compare
# it with.

@njit(cache=True, error_model="numpy", parallel=True)
def _shrink_modulate(V, E, rest_inv, e2, e3, w, valid, r, t, s_out, m_out):  # pragma: no cover
    """Equation 4 per query (averaged over both sides), then Equation 5 with r per query.

    E (e, 2) the edges used and rest_inv (e,) their 1 / rest length (0: keep t = 1);
    e2, e3 (2, j) the edges v1v2 and v1v3 of each query side; w (2, j, 2) their
    weights; t (e,) scratch for the edge scale factors. Every iteration writes
    its own entries, so the parallel loops give the same bytes as serial ones.
    """
    for e in prange(E.shape[0]):
        a = E[e, 0]
        b = E[e, 1]
        dx = V[b, 0] - V[a, 0]
        dy = V[b, 1] - V[a, 1]
        dz = V[b, 2] - V[a, 2]
        ri = rest_inv[e]
        t[e] = np.sqrt(dx * dx + dy * dy + dz * dz) * ri if ri > 0 else 1.0
    for q in prange(e2.shape[1]):
        acc = 0.0
        cnt = 0
        for side in range(2):
            if valid[side, q]:
                t2 = t[e2[side, q]]
                t3 = t[e3[side, q]]
                # 1 - L'/L with L'/L = 1 / (w2 / t2 + w3 / t3), one division;
                # collapsed edges (den = 0) mean full shrinkage
                den = w[side, q, 0] * t3 + w[side, q, 1] * t2
                acc += 1.0 - (t2 * t3 / den if den > 0.0 else 0.0)
                cnt += 1
        s = acc / cnt if cnt > 0 else 0.0
        s_out[q] = s
        rr = r[q]
        ss = min(s, 1.0)
        if ss >= 0.0:
            m_out[q] = rr + (1.0 - rr) * ss
        elif rr > 0.0:
            m_out[q] = rr * np.exp((1.0 - rr) * ss / rr)
        else:
            m_out[q] = 0.0


@njit(cache=True, parallel=True)
def _face_normals(V, F, fids, fn):  # pragma: no cover (compiled)
    """fn[f] = (v1 - v0) x (v2 - v0) for the faces ``fids`` (length = twice the area)."""
    for i in prange(fids.shape[0]):
        f = fids[i]
        a = F[f, 0]
        b = F[f, 1]
        c = F[f, 2]
        ux = V[b, 0] - V[a, 0]
        uy = V[b, 1] - V[a, 1]
        uz = V[b, 2] - V[a, 2]
        vx = V[c, 0] - V[a, 0]
        vy = V[c, 1] - V[a, 1]
        vz = V[c, 2] - V[a, 2]
        fn[f, 0] = uy * vz - uz * vy
        fn[f, 1] = uz * vx - ux * vz
        fn[f, 2] = ux * vy - uy * vx


@njit(cache=True, parallel=True)
def _gather_normals(fn, vptr, vfaces, rows, N):  # pragma: no cover (compiled)
    """N[v] = normalised sum of fn over v's faces, for v in ``rows`` (a fixed order: no races)."""
    for i in prange(rows.shape[0]):
        v = rows[i]
        x = 0.0
        y = 0.0
        z = 0.0
        for p in range(vptr[v], vptr[v + 1]):
            f = vfaces[p]
            x += fn[f, 0]
            y += fn[f, 1]
            z += fn[f, 2]
        ln = np.sqrt(x * x + y * y + z * z)
        if ln > 0:
            x /= ln
            y /= ln
            z /= ln
        N[v, 0] = x
        N[v, 1] = y
        N[v, 2] = z


@njit(cache=True)
def _displace_kernel(V, N0, qv, prof, m, D, out):  # pragma: no cover (compiled)
    """out = V + N0 * sum_q m_q S_q at the touched vertices; D (n,) scratch."""
    out[:] = V
    for q in range(qv.shape[0]):
        D[qv[q]] = 0.0
    for q in range(qv.shape[0]):
        D[qv[q]] += m[q] * prof[q]
    for q in range(qv.shape[0]):
        v = qv[q]
        d = D[v]
        if d != 0.0:
            out[v, 0] = V[v, 0] + N0[v, 0] * d
            out[v, 1] = V[v, 1] + N0[v, 1] * d
            out[v, 2] = V[v, 2] + N0[v, 2] * d


def _vertex_faces(F: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR of the faces around each vertex: (vptr (n+1,), vfaces)."""
    flat = F.reshape(-1)
    order = np.argsort(flat, kind="stable")
    vfaces = (order // 3).astype(np.int64)
    vptr = np.searchsorted(flat[order], np.arange(n + 1)).astype(np.int64)
    return vptr, vfaces



class FrameUpdaterBefore:
    """Shrinkage, modulation, displacement and normals of one frame, precomputed.

    Parameters
    ----------
    V_rest : (n, 3) ndarray
        Rest positions (undisplaced), mm.
    F : (m, 3) ndarray of int
    UV : (n, 2) ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    wrap_u : bool, optional
        Texture u is periodic (default False, or the TextureSpace's).
    fields : sequence of (n, 2) ndarray
        The fine-scale direction fields (usually two); may be empty.
    r_fine : float
        r of Equation 5 for the fine wrinkles.
    wrinkles : large_wrinkles.WrinkleSet, optional
        The large-scale wrinkles over this mesh (``ids``, ``profile``,
        ``tangent`` and ``wrinkles`` with each one's ``r``).
    r_large : sequence of float, optional
        r per wrinkle; default each wrinkle's own ``r``.
    threads : int
        Threads for the compiled loops (same results for any count). 1 is
        fastest on a busy machine (idle-waiting threads cost more than they
        save there); 2 or more help on an idle one.

    Examples
    --------
    >>> up = FrameUpdater(V, F, UV, fields=[f1, f2], wrinkles=ws)   # doctest: +SKIP
    >>> state = up.update(skinned_V)                                  # doctest: +SKIP
    >>> state.V, state.N, state.s_fine                                # doctest: +SKIP
    """

    def __init__(self, V_rest: np.ndarray, F: np.ndarray, UV: np.ndarray,
                 wrap_u: bool | None = None,
                 fields=(), r_fine: float = R_FINE_DEFAULT, wrinkles=None,
                 r_large=None, threads: int = 1) -> None:
        import numba
        self.threads = max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS))
        self.V_rest = np.ascontiguousarray(V_rest, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        ts = as_texture_space(UV, wrap_u)
        self.UV = np.asarray(ts.uv, dtype=np.float64)
        self.texture_space = ts.with_UV(self.UV)
        n = len(self.V_rest)
        self.n = n
        if not 0.0 <= r_fine <= 1.0:
            raise ValueError("r_fine must lie in [0, 1]")
        self.r_fine = float(r_fine)
        self.n_fields = len(fields)
        verts = [np.arange(n)] * self.n_fields
        dirs = [np.asarray(f, dtype=np.float64).reshape(n, 2) for f in fields]
        self.wrinkles = wrinkles
        self.large_ids: list[np.ndarray] = []
        profile: list[np.ndarray] = []
        if wrinkles is not None:
            self.large_ids = [np.asarray(i, dtype=np.int64) for i in wrinkles.ids]
            profile = [np.asarray(p, dtype=np.float64) for p in wrinkles.profile]
            verts += self.large_ids
            dirs += [np.asarray(t, dtype=np.float64).reshape(-1, 2) for t in wrinkles.tangent]
            if r_large is None:
                r_large = [w.r for w in wrinkles.wrinkles]
        self.r_large = np.asarray(r_large if r_large is not None else [], dtype=np.float64)
        if len(self.r_large) != len(self.large_ids):
            raise ValueError(f"r_large has {len(self.r_large)} entries for "
                             f"{len(self.large_ids)} wrinkles")
        if np.any((self.r_large < 0) | (self.r_large > 1)):
            raise ValueError("every wrinkle's r must lie in [0, 1]")
        q_v = np.concatenate(verts) if verts else np.zeros(0, np.int64)
        q_d = np.concatenate(dirs) if dirs else np.zeros((0, 2))
        self.op = ShrinkageOperator(self.texture_space, self.F, q_d, vertices=q_v,
                                    rest=self.V_rest)
        self._k = self.op.kernel_arrays()
        nl = [len(i) for i in self.large_ids]
        self._nl = int(sum(nl))
        self._bounds = np.cumsum(nl)[:-1] if nl else np.zeros(0, np.int64)
        self._r_q = np.concatenate([np.full(n * self.n_fields, self.r_fine),
                                    np.repeat(self.r_large, nl)])
        self._qv_large = np.concatenate(self.large_ids) if self._nl else np.zeros(0, np.int64)
        self._prof = np.concatenate(profile) if self._nl else np.zeros(0)
        j = len(q_v)
        self._s = np.empty(j)
        self._m = np.empty(j)
        self._D = np.zeros(n)
        self._t = np.empty(len(self._k[0]))
        touched = np.zeros(n, dtype=bool)
        touched[self._qv_large] = True
        self._touched = np.flatnonzero(touched).astype(np.int64)
        self._faces_touched = np.flatnonzero(touched[self.F].any(axis=1)).astype(np.int64)
        self._all_faces = np.arange(len(self.F), dtype=np.int64)
        self._all_vertices = np.arange(n, dtype=np.int64)
        self._vptr, self._vfaces = _vertex_faces(self.F, n)
        self._fn = np.zeros((len(self.F), 3))

    def update(self, V_deformed: np.ndarray) -> SimpleNamespace:
        """Shrinkage, M(s), displacement and normals for one frame.

        Parameters
        ----------
        V_deformed : (n, 3) ndarray
            The animated, undisplaced positions.

        Returns
        -------
        FrameState
            Its arrays are new (not views of the updater's scratch).
        """
        import numba
        V = np.ascontiguousarray(V_deformed, dtype=np.float64)
        if V.shape != (self.n, 3):
            raise ValueError(f"V_deformed must be ({self.n}, 3), got {V.shape}")
        before = numba.get_num_threads()
        numba.set_num_threads(self.threads)
        try:
            return self._update(V)
        finally:
            numba.set_num_threads(before)

    def _update(self, V: np.ndarray) -> SimpleNamespace:
        t = {}
        t0 = time.perf_counter()
        _shrink_modulate(V, *self._k, self._r_q, self._t, self._s, self._m)
        t1 = time.perf_counter()
        t["shrinkage_modulation"] = t1 - t0
        nf = self.n_fields * self.n
        s_fine = self._s[:nf].reshape(self.n_fields, self.n).copy()
        m_fine = self._m[:nf].reshape(self.n_fields, self.n).copy()
        N = np.empty_like(V)
        if self._nl:
            # normals at the touched vertices only, from the faces around them
            _face_normals(V, self.F, self._faces_touched, self._fn)
            _gather_normals(self._fn, self._vptr, self._vfaces, self._touched, N)
            Vd = np.empty_like(V)
            _displace_kernel(V, N, self._qv_large, self._prof, self._m[nf:], self._D, Vd)
        else:
            Vd = V.copy()
        t2 = time.perf_counter()
        t["displacement"] = t2 - t1
        _face_normals(Vd, self.F, self._all_faces, self._fn)
        _gather_normals(self._fn, self._vptr, self._vfaces, self._all_vertices, N)
        t3 = time.perf_counter()
        t["normals"] = t3 - t2
        s_l, m_l = self._s[nf:].copy(), self._m[nf:].copy()
        return SimpleNamespace(V=Vd, N=N, s_fine=s_fine, m_fine=m_fine,
                          s_large=np.split(s_l, self._bounds) if self._nl else [],
                          large_amplitude=np.split(m_l, self._bounds) if self._nl else [],
                          timings=t)



@njit(cache=True, parallel=True)
def _skin_csr(V, indptr, indices, data, A, out):  # pragma: no cover (compiled)
    """Linear blend skinning with CSR weights: out_i = sum_k w_ik A_k [v_i; 1].

    A (k, 12) is each bone's 3x4 matrix row-major; a vertex whose weights sum
    to less than 1 keeps the rest of its weight at its rest position.
    """
    for i in prange(V.shape[0]):
        x = V[i, 0]
        y = V[i, 1]
        z = V[i, 2]
        ox = 0.0
        oy = 0.0
        oz = 0.0
        ws = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            k = indices[p]
            wk = data[p]
            ws += wk
            ox += wk * (A[k, 0] * x + A[k, 1] * y + A[k, 2] * z + A[k, 3])
            oy += wk * (A[k, 4] * x + A[k, 5] * y + A[k, 6] * z + A[k, 7])
            oz += wk * (A[k, 8] * x + A[k, 9] * y + A[k, 10] * z + A[k, 11])
        free = 1.0 - ws
        out[i, 0] = ox + free * x
        out[i, 1] = oy + free * y
        out[i, 2] = oz + free * z


def skin_before(V_rest: np.ndarray, weights, matrices: np.ndarray, threads: int = 1) -> np.ndarray:
    """Linear blend skinning: each vertex moved by its bones' weighted matrices.

    Parameters
    ----------
    V_rest : (n, 3) ndarray
    weights : (n, k) ndarray or scipy sparse matrix
        Rows sum to 1 for skinned vertices; a zero row leaves the vertex at rest.
    matrices : (k, 4, 4) ndarray
        Skinning matrices (:meth:`Skeleton.skinning_matrices`).
    threads : int
        Threads of the compiled loop for sparse weights (1 is best on a busy machine).

    Returns
    -------
    (n, 3) ndarray
    """
    V = np.ascontiguousarray(V_rest, dtype=np.float64)
    k = matrices.shape[0]
    A = np.ascontiguousarray(matrices[:, :3, :]).reshape(k, 12)
    if sp.issparse(weights):
        # compiled loop over the few bones of each vertex (the usual case: 4 or fewer)
        W = weights if sp.isspmatrix_csr(weights) or isinstance(weights, sp.csr_array) \
            else sp.csr_matrix(weights)
        out = np.empty_like(V)
        import numba
        before = numba.get_num_threads()
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        try:
            _skin_csr(V, W.indptr, W.indices, np.asarray(W.data, dtype=np.float64), A, out)
        finally:
            numba.set_num_threads(before)
        return out
    else:
        W = np.asarray(weights, dtype=np.float64)
        B = W @ A
        wsum = W.sum(axis=1)
    B = B.reshape(-1, 3, 4)
    out = np.einsum("nij,nj->ni", B[:, :, :3], V) + B[:, :, 3]
    # vertices no bone moves (zero rows) stay where they are
    free = 1.0 - wsum
    if np.any(np.abs(free) > 1e-12):
        out += free[:, None] * V
    return out


