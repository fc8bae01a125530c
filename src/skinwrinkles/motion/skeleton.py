"""Articulated skeletons and linear blend skinning (Section 4: body parts move by bones).

A skeleton is a tree of bones, each with a rest head, tail and roll (the
MakeHuman/Blender convention). A bone's own frame has its y axis along
head -> tail and its x and z axes fixed by the roll, as Blender computes them
(:func:`bone_frame`); for a MakeHuman finger the local x axis is the hinge, so a
positive rotation about x curls the finger. A pose gives each bone a rotation
in its own frame as Euler angles in degrees, applied intrinsically in the
order x, y, z. Forward kinematics turns a pose into one 4x4 matrix per bone
that takes rest positions to posed positions, and linear blend skinning moves
each vertex by the weighted sum of its bones' matrices::

    v' = sum_k w_k M_k v

Refined meshes animate with weights interpolated at their new vertices (the
refinement carries ``weights`` as an attribute), so :func:`skin` is all they need.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from numba import njit, prange

from skinwrinkles.core.errors import SceneError
from skinwrinkles.core.concurrency import run_pair

__all__ = ["Skeleton", "bone_frame", "skin", "Skinner", "skeleton_of_part"]


def bone_frame(head: np.ndarray, tail: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """The rest orientation of a bone: columns x, y, z with y along head -> tail.

    Follows Blender's ``vec_roll_to_mat3``: the shortest rotation taking the
    world y axis onto the bone, then a rotation by ``roll`` (radians) about it.

    Parameters
    ----------
    head, tail : (3,) ndarray
    roll : float
        Radians.

    Returns
    -------
    (3, 3) ndarray
        Orthonormal, determinant +1.

    Examples
    --------
    A bone along +y at rest: its frame is the identity rotation.

    >>> from skinwrinkles.motion.skeleton import bone_frame
    >>> bone_frame(np.zeros(3), np.array([0, 10.0, 0]))
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    v = np.asarray(tail, dtype=np.float64) - np.asarray(head, dtype=np.float64)
    n = np.linalg.norm(v)
    if n == 0:
        raise ValueError("a bone's head and tail coincide")
    x, y, z = v / n
    theta_alt = x * x + z * z
    if theta_alt > 1e-24 or y > 0:
        # 1 + y, computed without cancellation near -y (Blender uses a float32
        # series there; in float64 this closed form is exact)
        theta = 1.0 + y if y >= 0 else theta_alt / (1.0 - y)
        B = np.array([[1 - x * x / theta, x, -x * z / theta],
                      [-x, y, -z],
                      [-x * z / theta, z, 1 - z * z / theta]])
    else:  # pointing down -y
        B = np.diag([-1.0, -1.0, 1.0])
    R = Rotation.from_rotvec(np.array([x, y, z]) * roll).as_matrix()
    return R @ B


class Skeleton:
    """A bone tree at rest, and forward kinematics of poses.

    Parameters
    ----------
    names : list of str, (k,)
    parents : (k,) ndarray of int
        Parent index of each bone, -1 for a root.
    heads, tails : (k, 3) ndarray
        Rest positions, mm.
    rolls : (k,) ndarray, optional
        Radians (Blender convention); default 0.
    frames : (k, 3, 3) ndarray, optional
        Rest orientations given directly (columns x, y, z), overriding rolls.
    """

    def __init__(self, names: list[str], parents: np.ndarray, heads: np.ndarray,
                 tails: np.ndarray, rolls: np.ndarray | None = None,
                 frames: np.ndarray | None = None) -> None:
        self.names = list(names)
        self.parents = np.asarray(parents, dtype=np.int64)
        self.heads = np.asarray(heads, dtype=np.float64)
        self.tails = np.asarray(tails, dtype=np.float64)
        k = len(self.names)
        if self.parents.shape != (k,) or self.heads.shape != (k, 3) or self.tails.shape != (k, 3):
            raise ValueError("names, parents, heads and tails must agree in length")
        self.index = {n: i for i, n in enumerate(self.names)}
        rolls = np.zeros(k) if rolls is None else np.asarray(rolls, dtype=np.float64)
        if frames is None:
            frames = np.stack([bone_frame(h, t, r) for h, t, r in
                               zip(self.heads, self.tails, rolls)]) if k else np.zeros((0, 3, 3))
        self.frames = np.asarray(frames, dtype=np.float64)
        # topological order: parents before children
        order, seen = [], np.zeros(k, dtype=bool)
        while len(order) < k:
            progressed = False
            for i in range(k):
                p = self.parents[i]
                if not seen[i] and (p < 0 or seen[p]):
                    order.append(i)
                    seen[i] = True
                    progressed = True
            if not progressed:
                raise ValueError("the bone parents form a cycle")
        self.order = np.array(order, dtype=np.int64)
        # rest global matrices and each bone's rest transform relative to its parent
        self.rest = np.tile(np.eye(4), (k, 1, 1))
        self.rest[:, :3, :3] = self.frames
        self.rest[:, :3, 3] = self.heads
        self.rest_inv = np.linalg.inv(self.rest) if k else self.rest
        self.local_rest = self.rest.copy()
        for i in range(k):
            p = self.parents[i]
            if p >= 0:
                self.local_rest[i] = self.rest_inv[p] @ self.rest[i]

    def __len__(self) -> int:
        return len(self.names)

    def check(self, bones, place: str = "animation") -> None:
        """Raise SceneError naming a bone that is not in the rig, with close names.

        Parameters
        ----------
        bones : iterable of str
            Bone names (a keyframe's ``rotations`` keys).
        place : str
            Where in the scene they are, for the message.
        """
        import difflib
        for b in bones:
            if b not in self.index:
                close = difflib.get_close_matches(b, self.names, n=3, cutoff=0.5)
                hint = ("close names: " + ", ".join(close)) if close else \
                    ("bones: " + ", ".join(self.names[:10]) + " ...")
                raise SceneError(f"no bone named '{b}' in this rig", place=place, fix=hint)

    def global_matrices(self, rotations: dict[str, list[float]] | None = None) -> np.ndarray:
        """Posed global frames of the bones.

        Parameters
        ----------
        rotations : dict of str to [rx, ry, rz], optional
            Degrees, intrinsic x then y then z, in each bone's own frame; bones not
            named stay at rest.

        Returns
        -------
        (k, 4, 4) float ndarray
            Bone-to-world matrices, mm.
        """
        ids, ang = self._pose_arrays(rotations)
        G = np.empty((len(self.names), 4, 4))
        S = np.empty_like(G)
        _forward_kinematics(self.local_rest, self.parents, self.order, self.rest_inv, ids, ang,
                            G, S)
        return G

    def _pose_arrays(self, rotations) -> tuple[np.ndarray, np.ndarray]:
        """The posed bones' indices and their angles in radians, (j,) and (j, 3)."""
        rotations = rotations or {}
        self.check(rotations)
        if not rotations:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        ids = np.fromiter((self.index[b] for b in rotations), np.int64, len(rotations))
        ang = np.radians(np.array(list(rotations.values()), dtype=np.float64).reshape(-1, 3))
        return ids, ang

    def skinning_matrices(self, rotations: dict[str, list[float]] | None = None) -> np.ndarray:
        """Matrices taking rest positions to posed ones; identity at rest.

        Parameters
        ----------
        rotations : dict of str to [rx, ry, rz], optional
            Degrees, as for :meth:`global_matrices`.

        Returns
        -------
        (k, 4, 4) float ndarray
            One per bone, for linear blend skinning.
        """
        ids, ang = self._pose_arrays(rotations)
        G = np.empty((len(self.names), 4, 4))
        S = np.empty_like(G)
        _forward_kinematics(self.local_rest, self.parents, self.order, self.rest_inv, ids, ang,
                            G, S)
        return S

    def pose_points(self, rotations: dict[str, list[float]] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Posed heads and tails of the bones, for drawing the skeleton.

        Parameters
        ----------
        rotations : dict of str to [rx, ry, rz], optional
            Degrees, as for :meth:`global_matrices`.

        Returns
        -------
        heads, tails : (k, 3) float ndarray
            mm.
        """
        M = self.skinning_matrices(rotations)
        h = np.einsum("kij,kj->ki", M[:, :3, :3], self.heads) + M[:, :3, 3]
        t = np.einsum("kij,kj->ki", M[:, :3, :3], self.tails) + M[:, :3, 3]
        return h, t


@njit(cache=True)
def _mul4(A, B, out):  # pragma: no cover (compiled)
    """out = A @ B for 4x4 matrices (out may not alias A or B)."""
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@njit(cache=True)
def _forward_kinematics(local_rest, parents, order, rest_inv, ids, ang, G, S):  # pragma: no cover
    """G: posed bone-to-world frames; S = G @ rest_inv, the skinning matrices.

    ``ang`` (j, 3) radians, intrinsic x then y then z (scipy's "XYZ"), for the
    bones ``ids``; every other bone keeps its rest orientation.
    """
    k = local_rest.shape[0]
    local = np.zeros((k, 4, 4))
    for i in range(k):
        for d in range(4):
            local[i, d, d] = 1.0
    for p in range(ids.shape[0]):
        ca, sa = np.cos(ang[p, 0]), np.sin(ang[p, 0])
        cb, sb = np.cos(ang[p, 1]), np.sin(ang[p, 1])
        cc, sc = np.cos(ang[p, 2]), np.sin(ang[p, 2])
        R = local[ids[p]]
        # Rx(a) Ry(b) Rz(c)
        R[0, 0] = cb * cc
        R[0, 1] = -cb * sc
        R[0, 2] = sb
        R[1, 0] = sa * sb * cc + ca * sc
        R[1, 1] = -sa * sb * sc + ca * cc
        R[1, 2] = -sa * cb
        R[2, 0] = -ca * sb * cc + sa * sc
        R[2, 1] = ca * sb * sc + sa * cc
        R[2, 2] = ca * cb
    base = np.empty((4, 4))
    for o in range(k):
        i = order[o]
        p = parents[i]
        if p < 0:
            _mul4(local_rest[i], local[i], G[i])
        else:
            _mul4(G[p], local_rest[i], base)
            _mul4(base, local[i], G[i])
        _mul4(G[i], rest_inv[i], S[i])


@njit(cache=True, inline="always")
def _skin_vertex(V, indptr, indices, data, A, out, i):  # pragma: no cover (compiled)
    """Vertex i of :func:`_skin_csr`: out_i = sum_k w_ik A_k [v_i; 1] + (1 - sum_k w_ik) v_i."""
    x = V[i, 0]
    y = V[i, 1]
    z = V[i, 2]
    ox = 0.0
    oy = 0.0
    oz = 0.0
    ws = 0.0
    for p in range(indptr[i], indptr[i + 1]):
        k = np.uint64(indices[p])   # unsigned: no negative-index wrap-around per access
        wk = data[p]
        ws += wk
        ox += wk * (A[k, 0] * x + A[k, 1] * y + A[k, 2] * z + A[k, 3])
        oy += wk * (A[k, 4] * x + A[k, 5] * y + A[k, 6] * z + A[k, 7])
        oz += wk * (A[k, 8] * x + A[k, 9] * y + A[k, 10] * z + A[k, 11])
    free = 1.0 - ws
    out[i, 0] = ox + free * x
    out[i, 1] = oy + free * y
    out[i, 2] = oz + free * z


@njit(cache=True, parallel=True)
def _skin_csr(V, indptr, indices, data, A, out):  # pragma: no cover (compiled)
    """Linear blend skinning with CSR weights: out_i = sum_k w_ik A_k [v_i; 1].

    A (k, 12) is each bone's 3x4 matrix row-major; a vertex whose weights sum
    to less than 1 keeps the rest of its weight at its rest position.
    """
    for i in prange(V.shape[0]):
        _skin_vertex(V, indptr, indices, data, A, out, i)


@njit(cache=True)
def _skin_csr_serial(V, indptr, indices, data, A, out):  # pragma: no cover (compiled)
    """:func:`_skin_csr` on one thread (no parallel start-up: the usual per-frame case).

    A (k, 12) is each bone's 3x4 matrix row-major; a vertex whose weights sum
    to less than 1 keeps the rest of its weight at its rest position.
    """
    for i in range(V.shape[0]):
        _skin_vertex(V, indptr, indices, data, A, out, i)


def skin(V_rest: np.ndarray, weights, matrices: np.ndarray, threads: int = 1,
         out: np.ndarray | None = None) -> np.ndarray:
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
    out : (n, 3) float64 ndarray, optional
        Write the result here (with sparse weights, no allocation per frame).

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
        if out is None:
            out = np.empty_like(V)
        elif out.shape != V.shape or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float64 array of shape {V.shape}")
        data = W.data if W.data.dtype == np.float64 else W.data.astype(np.float64)
        if threads <= 1:
            _skin_csr_serial(V, W.indptr, W.indices, data, A, out)
            return out
        import numba
        before = numba.get_num_threads()
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        try:
            _skin_csr(V, W.indptr, W.indices, data, A, out)
        finally:
            numba.set_num_threads(before)
        return out
    else:
        W = np.asarray(weights, dtype=np.float64)
        B = W @ A
        wsum = W.sum(axis=1)
    B = B.reshape(-1, 3, 4)
    res = np.einsum("nij,nj->ni", B[:, :, :3], V) + B[:, :, 3]
    # vertices no bone moves (zero rows) stay where they are
    free = 1.0 - wsum
    if np.any(np.abs(free) > 1e-12):
        res += free[:, None] * V
    if out is not None:
        out[...] = res
        return out
    return res


@njit(cache=True, error_model="numpy", inline="always")
def _skin_row(o, w, x, y, z, b0, b1, b2, b3):  # pragma: no cover (compiled)
    """o += w (b0 x + b1 y + b2 z + b3), elementwise over contiguous rows."""
    for i in range(o.shape[0]):
        o[i] += w[i] * (b0 * x[i] + b1 * y[i] + b2 * z[i] + b3)


@njit(cache=True, error_model="numpy")
def _weight_sums(indptr, data, out):  # pragma: no cover (compiled)
    """out[i] = sum of row i's weights, in CSR order (as :func:`_skin_vertex` sums them)."""
    for i in range(out.shape[0]):
        ws = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            ws += data[p]
        out[i] = ws


@njit(cache=True, error_model="numpy", inline="always")
def _skin_group(g, X, Y, Z, gstart, gbptr, gbones, woff, wflat, A, ox, oy,
                oz):  # pragma: no cover (compiled)
    """Group g's rows of ox, oy, oz: its bones' weighted transforms, one row loop each."""
    s0 = gstart[g]
    s1 = gstart[g + 1]
    c = s1 - s0
    xg = X[s0:s1]
    yg = Y[s0:s1]
    zg = Z[s0:s1]
    o0 = ox[s0:s1]
    o1 = oy[s0:s1]
    o2 = oz[s0:s1]
    o0[:] = 0.0
    o1[:] = 0.0
    o2[:] = 0.0
    for kk in range(gbptr[g], gbptr[g + 1]):
        k = gbones[kk]
        wb = woff[g] + (kk - gbptr[g]) * c
        w = wflat[wb:wb + c]
        _skin_row(o0, w, xg, yg, zg, A[k, 0], A[k, 1], A[k, 2], A[k, 3])
        _skin_row(o1, w, xg, yg, zg, A[k, 4], A[k, 5], A[k, 6], A[k, 7])
        _skin_row(o2, w, xg, yg, zg, A[k, 8], A[k, 9], A[k, 10], A[k, 11])


@njit(cache=True, error_model="numpy", inline="always")
def _skin_put(i, X, Y, Z, free, ox, oy, oz, perm, out):  # pragma: no cover (compiled)
    """out[perm[i]] = row i's sums plus its unweighted share (``free``) of the rest point."""
    v = perm[i]
    f = free[i]
    out[v, 0] = ox[i] + f * X[i]
    out[v, 1] = oy[i] + f * Y[i]
    out[v, 2] = oz[i] + f * Z[i]


@njit(cache=True, error_model="numpy")
def _skin_groups(X, Y, Z, gstart, gbptr, gbones, woff, wflat, A, free, ox, oy, oz, perm,
                 out):  # pragma: no cover (compiled)
    """:func:`_skin_csr_serial` with the vertices grouped by their set of bones.

    The vertices of group g, [gstart[g], gstart[g + 1]) in the grouped order
    (``perm`` gives each one's row of ``out``), all have the bones
    gbones[gbptr[g]:gbptr[g + 1]], ascending; X, Y, Z are their rest coordinates,
    free 1 - the sum of their weights, and wflat[woff[g] + k c_g + i] the weight
    of bone k of the group at its i-th vertex (c_g vertices). Within a group every
    bone's matrix is the same for all vertices, so each coordinate's loop is plain
    arithmetic on contiguous rows (slices: no negative-index test; one array
    written per loop: it compiles to vector instructions); each vertex's sums run
    over its bones in the CSR order with the operations of :func:`_skin_vertex`:
    the same bits. ox, oy, oz (n,) are scratch.
    """
    for g in range(gstart.shape[0] - 1):
        _skin_group(g, X, Y, Z, gstart, gbptr, gbones, woff, wflat, A, ox, oy, oz)
    for i in range(perm.shape[0]):
        _skin_put(i, X, Y, Z, free, ox, oy, oz, perm, out)


@njit(cache=True, error_model="numpy", nogil=True)
def _skin_range(g0, g1, X, Y, Z, gstart, gbptr, gbones, woff, wflat, A, free, ox, oy, oz,
                perm, out):  # pragma: no cover (compiled)
    """:func:`_skin_groups` for the groups [g0, g1) only (their vertices' rows of
    ``out``): two ranges run side by side give the same bits as the whole."""
    for g in range(g0, g1):
        _skin_group(g, X, Y, Z, gstart, gbptr, gbones, woff, wflat, A, ox, oy, oz)
    for i in range(gstart[g0], gstart[g1]):
        _skin_put(i, X, Y, Z, free, ox, oy, oz, perm, out)


class Skinner:
    """Linear blend skinning of one mesh with fixed sparse weights, laid out once.

    :func:`skin` for a mesh that is skinned frame after frame: the vertices are
    grouped by their set of bones (a hand of 15,000 vertices and 22 bones has
    about 100 such sets), so a frame is one compiled loop over contiguous rows per
    group, bone and coordinate (vector instructions), two to three times as fast as
    the per-vertex loop of :func:`skin`, with the same bits.

    Parameters
    ----------
    V_rest : (n, 3) ndarray
        Rest positions.
    weights : (n, k) ndarray or scipy sparse matrix
        Rows sum to 1 for skinned vertices; a zero row leaves the vertex at rest.
    threads : int
        1 (default): the grouped serial loop; 2 or more: the groups split in two
        halves of about as many vertices, skinned side by side on the caller's
        thread and a helper thread (:func:`~skinwrinkles.core.concurrency.run_pair`;
        the same bits).

    Examples
    --------
    >>> sk = Skinner(V_rest, W)                               # doctest: +SKIP
    >>> V = sk(skeleton.skinning_matrices(pose))              # doctest: +SKIP
    """

    def __init__(self, V_rest: np.ndarray, weights, threads: int = 1) -> None:
        V = np.ascontiguousarray(V_rest, dtype=np.float64)
        if V.ndim != 2 or V.shape[1] != 3:
            raise ValueError(f"V_rest must be (n, 3), got {V.shape}")
        W = sp.csr_matrix(weights, dtype=np.float64)
        if W.shape[0] != len(V):
            raise ValueError(f"weights has {W.shape[0]} rows for {len(V)} vertices")
        W.sort_indices()
        self.V_rest, self.weights, self.threads = V, W, max(1, int(threads))
        self.n, self.k = len(V), W.shape[1]
        n = self.n
        # group the vertices by their bone set (in the order the sets first appear)
        rows = [tuple(W.indices[W.indptr[i]:W.indptr[i + 1]]) for i in range(n)]
        keys = {}
        gid = np.fromiter((keys.setdefault(r, len(keys)) for r in rows), np.int64, n)
        order = np.argsort(gid, kind="stable")
        sets = list(keys)
        counts = np.bincount(gid, minlength=len(sets))
        self._perm = order.astype(np.int64)
        self._gstart = np.r_[0, np.cumsum(counts)].astype(np.int64)
        m = np.array([len(b) for b in sets], dtype=np.int64)
        self._gbptr = np.r_[0, np.cumsum(m)].astype(np.int64)
        self._gbones = np.array([b for bs in sets for b in bs], dtype=np.int64)
        self._woff = np.r_[0, np.cumsum(m * counts)].astype(np.int64)
        wflat = np.empty(int(self._woff[-1]))
        for g in range(len(sets)):
            vs = order[self._gstart[g]:self._gstart[g + 1]]
            start = W.indptr[vs]
            for j in range(m[g]):
                a = self._woff[g] + j * counts[g]
                wflat[a:a + counts[g]] = W.data[start + j]
        self._wflat = wflat
        Vp = V[order]
        self._X, self._Y, self._Z = (np.ascontiguousarray(Vp[:, c]) for c in range(3))
        ws = np.empty(n)
        _weight_sums(W.indptr, W.data, ws)
        self._free = np.ascontiguousarray((1.0 - ws)[order])
        self._scratch = np.empty((3, n))
        # the split for two threads: the group boundary nearest half the vertices
        self._gmid = int(np.argmin(np.abs(self._gstart - n / 2))) if n else 0

    def __call__(self, matrices: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The skinned positions for one set of skinning matrices.

        Parameters
        ----------
        matrices : (k, 4, 4) ndarray
            Skinning matrices (:meth:`Skeleton.skinning_matrices`).
        out : (n, 3) float64 ndarray, optional
            Write the result here (no allocation per frame).

        Returns
        -------
        (n, 3) float64 ndarray
        """
        matrices = np.asarray(matrices, dtype=np.float64)
        if matrices.shape != (self.k, 4, 4):
            raise ValueError(f"matrices must be ({self.k}, 4, 4), got {matrices.shape}")
        if out is None:
            out = np.empty((self.n, 3))
        elif out.shape != (self.n, 3) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float64 array of shape {(self.n, 3)}")
        A = np.ascontiguousarray(matrices[:, :3, :]).reshape(self.k, 12)
        sc = self._scratch
        args = (self._X, self._Y, self._Z, self._gstart, self._gbptr, self._gbones,
                self._woff, self._wflat, A, self._free, sc[0], sc[1], sc[2], self._perm, out)
        if self.threads <= 1:
            _skin_groups(*args)
            return out
        ng = len(self._gstart) - 1
        run_pair(_skin_range, (0, self._gmid) + args, _skin_range, (self._gmid, ng) + args)
        return out


def skeleton_of_part(part) -> Skeleton:
    """The :class:`Skeleton` of a bundled body part.

    Parameters
    ----------
    part : skinwrinkles.mesh.parts.BodyPart
        A part with bones (the hand).

    Returns
    -------
    Skeleton
        Its bones, in the part's frame, mm.
    """
    if not getattr(part, "bone_names", None):
        raise SceneError(f"the part '{getattr(part, 'name', '?')}' has no skeleton",
                         place="animation.kind",
                         fix="use kind = \"muscles\" or \"blendshapes\", or a part with bones")
    rolls = getattr(part, "bone_rolls", None)
    frames = None
    if rolls is not None and len(rolls):
        # the rolls are Blender's, in Blender's frame (x_b = x, y_b = -z, z_b = y):
        # build each frame there and bring it back, so local x is the rig's hinge
        C = _MH_TO_BLENDER
        frames = np.stack([C.T @ bone_frame(C @ h, C @ t, r) for h, t, r in
                           zip(part.bone_heads, part.bone_tails, rolls)])
    return Skeleton(part.bone_names, part.bone_parents, part.bone_heads, part.bone_tails,
                    frames=frames)


#: MakeHuman's frame (+y up, +z forward) to Blender's (+z up, -y forward)
_MH_TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
