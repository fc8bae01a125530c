"""A glTF file's own motion: skins, morph targets and animations, as the glTF 2.0 spec plays them.

:func:`read_gltf_motion` reads every triangle primitive's rest positions (the
node's world transform applied, millimetres), its morph targets (with the
names of ``mesh.extras.targetNames``), its skin (joints, inverse bind matrices,
``JOINTS_n``/``WEIGHTS_n``) and the file's animations (every channel: node
translation, rotation, scale and morph weights; LINEAR, STEP and CUBICSPLINE
interpolation). :class:`GltfMotion` evaluates them at a time, or with joint
rotations and morph weights given by keyframes, giving the posed positions of
the file's vertices; :meth:`GltfMotion.on` maps them onto a loaded mesh's
vertices by position (the loader may weld or reorder them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skinwrinkles.core.errors import MeshError, SceneError

__all__ = ["GltfMotion", "read_gltf_motion", "vertex_map", "gltf_fix"]

_COMP = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}


def _accessor(g, blob: bytes, i: int) -> np.ndarray:
    """An accessor's values as float64 (or int64 for indices), sparse accessors applied."""
    acc = g.accessors[i]
    width = _WIDTH[acc.type]
    dt = np.dtype(_COMP[acc.componentType])
    if acc.bufferView is None:
        out = np.zeros((acc.count, width), dt)
    else:
        bv = g.bufferViews[acc.bufferView]
        stride = bv.byteStride or dt.itemsize * width
        start = (bv.byteOffset or 0) + (acc.byteOffset or 0)
        raw = np.frombuffer(blob, np.uint8, count=stride * (acc.count - 1) + dt.itemsize * width,
                            offset=start)
        # one row of width values every byteStride bytes (interleaved attributes)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(acc.count, width * dt.itemsize),
                                               strides=(stride, 1)).copy()
        out = rows.view(dt).reshape(acc.count, width)
    if acc.sparse is not None and acc.sparse.count:
        sp = acc.sparse
        ib = g.bufferViews[sp.indices.bufferView]
        idx = np.frombuffer(blob, _COMP[sp.indices.componentType], count=sp.count,
                            offset=(ib.byteOffset or 0) + (sp.indices.byteOffset or 0))
        vb = g.bufferViews[sp.values.bufferView]
        vals = np.frombuffer(blob, dt, count=sp.count * width,
                             offset=(vb.byteOffset or 0) + (sp.values.byteOffset or 0))
        out = out.copy()
        out[idx.astype(np.int64)] = vals.reshape(sp.count, width)
    if acc.componentType == 5126:
        res = out.astype(np.float64)
    elif acc.normalized:
        res = np.maximum(out.astype(np.float64) / _NORM[acc.componentType], -1.0)
    else:
        res = out.astype(np.int64)
    return res[:, 0] if width == 1 else res


def _trs_matrix(t, r, s) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    M = np.eye(4)
    M[:3, :3] = Rotation.from_quat(r).as_matrix() * np.asarray(s, float)
    M[:3, 3] = t
    return M


@dataclass
class _Prim:
    node: int
    skin: int | None
    V: np.ndarray                   # (p, 3) local positions, glTF units
    targets: list                   # (p, 3) deltas
    target_names: list
    default_weights: np.ndarray
    mesh: int
    joints: np.ndarray | None = None
    weights: np.ndarray | None = None


@dataclass
class _Channel:
    node: int
    path: str
    times: np.ndarray
    values: np.ndarray
    interpolation: str


@dataclass
class GltfMotion:
    """A glTF's primitives, skins and animations, ready to be evaluated.

    Made by :func:`read_gltf_motion`.

    Parameters
    ----------
    source : str
        The file, for messages.
    nodes : list of tuple
        Per node: name, parent index (-1 for a root), rest translation, rotation
        (x, y, z, w), scale, and its matrix (column-major, or None for TRS).
    prims : list
        The triangle primitives: node, skin, rest positions (glTF units), morph
        targets and their names, default weights, joints and weights.
    skins : list of (joints, inverse_bind) tuples
        Joint node indices and (k, 4, 4) inverse bind matrices.
    animations : list of (name, channels) tuples
        Each animation's channels: node, path, key times, values, interpolation.
    scale : float
        Millimetres per glTF unit (1000: glTF is metres).

    Attributes
    ----------
    clips : list of str
        The animations' names (``animation.clip`` picks one).
    joint_names : list of str
        The skins' joint nodes' names (what ``rotations`` keyframes name).
    target_names : list of str
        The morph targets' names (what ``shapes`` keyframes name).
    """

    source: str
    nodes: list = field(default_factory=list)      # (name, parent, t, r, s, matrix)
    prims: list = field(default_factory=list)
    skins: list = field(default_factory=list)      # (joints, ibm (k, 4, 4))
    animations: list = field(default_factory=list)  # (name, [channels])
    scale: float = 1000.0

    @property
    def clips(self) -> list[str]:
        return [name for name, _ in self.animations]

    @property
    def joint_names(self) -> list[str]:
        return sorted({self.nodes[j][0] for joints, _ in self.skins for j in joints})

    @property
    def target_names(self) -> list[str]:
        out: list[str] = []
        for p in self.prims:
            out += [n for n in p.target_names if n not in out]
        return out

    @property
    def has_skin(self) -> bool:
        return any(p.skin is not None for p in self.prims)

    @property
    def duration(self) -> float:
        ts = [c.times[-1] for _, chans in self.animations for c in chans if len(c.times)]
        return float(max(ts)) if ts else 0.0

    def clip_index(self, clip: str) -> int:
        """The animation ``clip`` names (a name or an index; '' = the first).

        Parameters
        ----------
        clip : str
            ``animation.clip``.

        Returns
        -------
        int
            The animation's index.

        Raises
        ------
        SceneError
            The file has no animation, or none by that name.
        """
        if not self.animations:
            raise SceneError(f"{self.source} has no animation", place="animation.kind",
                             fix=self._what_works())
        if clip == "":
            return 0
        names = self.clips
        if clip in names:
            return names.index(clip)
        if clip.isdigit() and int(clip) < len(names):
            return int(clip)
        raise SceneError(f"{self.source} has no animation '{clip}'", place="animation.clip",
                         fix=f"use one of {', '.join(repr(n) for n in names)}")

    # ------------------------------------------------------------------ evaluation
    def _local(self, t: float | None, clip: int, rotations: dict | None) -> list:
        from scipy.spatial.transform import Rotation
        local = [[np.array(n[2]), np.array(n[3]), np.array(n[4]), n[5]] for n in self.nodes]
        weights: dict[int, np.ndarray] = {}
        if t is not None and self.animations:
            for ch in self.animations[clip][1]:
                v = _sample(ch, t)
                if ch.path == "weights":
                    weights[ch.node] = v
                else:
                    local[ch.node][{"translation": 0, "rotation": 1, "scale": 2}[ch.path]] = v
                    local[ch.node][3] = None
        if rotations:
            by = {n[0]: i for i, n in enumerate(self.nodes)}
            for name, euler in rotations.items():
                i = by[name]
                q = (Rotation.from_quat(local[i][1]) *
                     Rotation.from_euler("xyz", euler, degrees=True)).as_quat()
                local[i][1], local[i][3] = q, None
        return local, weights

    def _world(self, local: list) -> np.ndarray:
        W = np.zeros((len(self.nodes), 4, 4))
        done = np.zeros(len(self.nodes), bool)

        def go(i):
            if done[i]:
                return W[i]
            t, r, s, m = local[i]
            M = np.asarray(m, float).reshape(4, 4).T if m is not None else _trs_matrix(t, r, s)
            p = self.nodes[i][1]
            W[i] = go(p) @ M if p >= 0 else M
            done[i] = True
            return W[i]
        for i in range(len(self.nodes)):
            go(i)
        return W

    def positions(self, t: float | None = None, clip: int = 0, rotations: dict | None = None,
                  shapes: dict | None = None) -> np.ndarray:
        """The posed positions of every primitive's vertices, stacked, mm.

        Parameters
        ----------
        t : float, optional
            Time in the animation ``clip``, seconds; None: the rest (nodes' own TRS).
        clip : int
            The animation's index.
        rotations : dict of str to [rx, ry, rz], optional
            Extra joint rotations, degrees about the joint's own axes (skeleton keyframes).
        shapes : dict of str to float, optional
            Morph-target weights by name (blend-shape keyframes); they replace the
            animated and default weights of the targets they name.

        Returns
        -------
        (p, 3) float64 ndarray
            mm, in the order of :attr:`prims`.
        """
        local, weights = self._local(t, clip, rotations)
        W = self._world(local)
        out = []
        for p in self.prims:
            w = np.array(weights.get(p.node, p.default_weights), float)
            if shapes:
                for k, name in enumerate(p.target_names):
                    if name in shapes:
                        w[k] = float(shapes[name])
            V = p.V.copy()
            for wk, d in zip(w, p.targets):
                if wk:
                    V = V + wk * d
            Vh = np.c_[V, np.ones(len(V))]
            if p.skin is None:
                X = Vh @ W[p.node].T
            else:
                joints, ibm = self.skins[p.skin]
                J = W[joints] @ ibm                           # joint matrices
                X = np.zeros_like(Vh)
                for c in range(p.joints.shape[1]):
                    X += p.weights[:, c:c + 1] * np.einsum("nij,nj->ni", J[p.joints[:, c]], Vh)
            out.append(X[:, :3])
        return np.concatenate(out) * self.scale

    def on(self, V: np.ndarray, tol_mm: float = 1e-3) -> np.ndarray:
        """For each vertex of a loaded mesh, the file vertex at its position (rest, mm).

        Parameters
        ----------
        V : (n, 3) float ndarray
            The loaded mesh's vertices, mm (as the mesh loader gives them).
        tol_mm : float
            How far a loaded vertex may lie from its file vertex.

        Returns
        -------
        (n,) int64 ndarray
            Index into :meth:`positions`' rows.
        """
        return vertex_map(self.positions(None), V, tol_mm, self.source)


def gltf_fix(motion: "GltfMotion") -> str:
    """What a refusal of a glTF's motion suggests: the sources the file does have.

    Parameters
    ----------
    motion : GltfMotion
        The file's motion.

    Returns
    -------
    str
        ``use kind = ...`` naming what works with this file.
    """
    has = []
    if motion.animations:
        has.append(f'kind = "file" (its {len(motion.animations)} animation(s))')
    if motion.target_names:
        has.append(f'kind = "blendshapes" with its {len(motion.target_names)} morph targets')
    if motion.has_skin:
        has.append('kind = "skeleton" with keyframes rotating its joints')
    has.append('kind = "cache", or animation.targets (poses as files)')
    return "use " + ", or ".join(has)


def vertex_map(P: np.ndarray, V: np.ndarray, tol_mm: float = 1e-3, source: str = "") -> np.ndarray:
    """The nearest row of ``P`` for each row of ``V``, refusing ones farther than ``tol_mm``.

    Parameters
    ----------
    P : (p, 3) ndarray
        Positions the motion moves, mm.
    V : (n, 3) ndarray
        The mesh's vertices, mm.
    tol_mm : float
        The largest distance accepted.
    source : str
        The file, for the message.

    Returns
    -------
    (n,) int64 ndarray
        Row of P per vertex.

    Raises
    ------
    MeshError
        A vertex has no file vertex within ``tol_mm``.
    """
    from scipy.spatial import cKDTree
    d, j = cKDTree(P).query(np.asarray(V, float))
    if len(d) and d.max() > tol_mm:
        raise MeshError(f"{int((d > tol_mm).sum())} vertices of the mesh are not where the file's "
                        f"rest pose puts them (up to {d.max():.3g} mm)", file=source,
                        place="animation.kind",
                        fix="export the file at its rest (bind) pose")
    return j.astype(np.int64)


def _sample(ch: _Channel, t: float) -> np.ndarray:
    """A channel's value at ``t`` (glTF: held before the first and after the last key)."""
    from scipy.spatial.transform import Rotation, Slerp
    T = ch.times
    cubic = ch.interpolation == "CUBICSPLINE"
    vals = ch.values.reshape(len(T), 3, -1)[:, 1] if cubic else ch.values.reshape(len(T), -1)
    if t <= T[0] or len(T) == 1:
        return vals[0].copy()
    if t >= T[-1]:
        return vals[-1].copy()
    i = int(np.searchsorted(T, t, side="right")) - 1
    dt = T[i + 1] - T[i]
    u = (t - T[i]) / dt
    if ch.interpolation == "STEP":
        return vals[i].copy()
    if cubic:
        a = ch.values.reshape(len(T), 3, -1)
        p0, m0 = a[i, 1], a[i, 2] * dt
        p1, m1 = a[i + 1, 1], a[i + 1, 0] * dt
        u2, u3 = u * u, u * u * u
        v = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + \
            (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1
        return v / np.linalg.norm(v) if ch.path == "rotation" else v
    if ch.path == "rotation":
        return Slerp([0.0, 1.0], Rotation.from_quat(vals[i:i + 2]))([u]).as_quat()[0]
    return (1 - u) * vals[i] + u * vals[i + 1]


def read_gltf_motion(path: str | Path) -> GltfMotion:
    """Read a glTF/GLB's primitives, skins, morph targets and animations.

    Parameters
    ----------
    path : str or Path
        The ``.gltf`` or ``.glb``.

    Returns
    -------
    GltfMotion
        Ready to evaluate; lengths in mm.

    Raises
    ------
    MeshError
        The file cannot be read as glTF, or has no triangle primitive.
    """
    import pygltflib as gl
    path = Path(path)
    try:
        g = gl.GLTF2().load(str(path))
        blob = g.binary_blob() if path.suffix.lower() == ".glb" else b""
        if path.suffix.lower() == ".gltf" and g.buffers:
            g.convert_buffers(gl.BufferFormat.BINARYBLOB)
            blob = g.binary_blob()
    except Exception as e:  # noqa: BLE001 (pygltflib raises many kinds)
        raise MeshError(f"cannot be read as glTF ({type(e).__name__}: {e})", file=str(path),
                        fix="export it again as glTF 2.0 (.glb)") from None
    blob = blob or b""
    parent = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}
    nodes = [(n.name or f"node{i}", parent.get(i, -1), n.translation or [0.0, 0.0, 0.0],
              n.rotation or [0.0, 0.0, 0.0, 1.0], n.scale or [1.0, 1.0, 1.0],
              n.matrix if n.matrix and n.matrix != [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
              else None) for i, n in enumerate(g.nodes)]
    m = GltfMotion(source=str(path), nodes=nodes)
    for s in g.skins or []:
        k = len(s.joints)
        ibm = (_accessor(g, blob, s.inverseBindMatrices).reshape(k, 4, 4).transpose(0, 2, 1)
               if s.inverseBindMatrices is not None else np.tile(np.eye(4), (k, 1, 1)))
        m.skins.append((np.asarray(s.joints, np.int64), ibm))
    for ni, n in enumerate(g.nodes):
        if n.mesh is None:
            continue
        mesh = g.meshes[n.mesh]
        names = list((mesh.extras or {}).get("targetNames", []))
        for prim in mesh.primitives:
            if prim.mode not in (None, 4):
                continue
            a = prim.attributes
            V = _accessor(g, blob, a.POSITION)
            tg = [(_accessor(g, blob, t["POSITION"]) if t.get("POSITION") is not None
                   else np.zeros_like(V)) for t in (prim.targets or [])]
            tn = [names[k] if k < len(names) else f"target{k}" for k in range(len(tg))]
            dw = np.array(mesh.weights or [0.0] * len(tg), float)
            p = _Prim(node=ni, skin=n.skin, V=V, targets=tg, target_names=tn,
                      default_weights=dw, mesh=n.mesh)
            if n.skin is not None:
                J, Wt = [], []
                q = 0
                while getattr(a, f"JOINTS_{q}", None) is not None:
                    J.append(_accessor(g, blob, getattr(a, f"JOINTS_{q}")))
                    Wt.append(_accessor(g, blob, getattr(a, f"WEIGHTS_{q}")))
                    q += 1
                if not J:
                    raise MeshError("a skinned mesh has no JOINTS_0/WEIGHTS_0", file=str(path),
                                    place=f"meshes[{n.mesh}]", fix="export it with its skin weights")
                p.joints, p.weights = np.concatenate(J, 1), np.concatenate(Wt, 1)
            m.prims.append(p)
    if not m.prims:
        raise MeshError("has no triangle mesh", file=str(path), fix="export the mesh as glTF 2.0")
    for ai, an in enumerate(g.animations or []):
        chans = []
        for ch in an.channels:
            if ch.target.node is None:
                continue
            smp = an.samplers[ch.sampler]
            chans.append(_Channel(node=ch.target.node, path=ch.target.path,
                                  times=_accessor(g, blob, smp.input).astype(np.float64),
                                  values=_accessor(g, blob, smp.output).astype(np.float64),
                                  interpolation=smp.interpolation or "LINEAR"))
        m.animations.append((an.name or f"animation{ai}", chans))
    return m
