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

__all__ = ["Skeleton", "bone_frame", "skin", "skeleton_of_part"]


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
