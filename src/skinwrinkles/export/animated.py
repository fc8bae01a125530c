"""One animated glTF: the character once, its motion, and the wrinkles as data an engine drives.

What :func:`animated_gltf` writes (docs/guide.md, "Animated export", says how
each maps onto Unreal, Unity and Blender material setups):

- **The mesh once**, at rest, undisplaced, split at its UV seams, with normals,
  tangents and UVs.
- **Its motion**, by what moves it in the scene:

  * a skeleton (``animation.kind = "skeleton"``): a glTF **skin**, one joint node
    per bone in the bone hierarchy, inverse bind matrices, ``JOINTS_n``/``WEIGHTS_n``
    (every influence the library uses, four per set; a vertex whose weights sum to
    less than 1 gives the rest to a static root joint, as the library's skinning
    keeps it at rest), and per-joint translation and rotation channels sampled at
    the frames (LINEAR): the joint matrices equal the library's skinning matrices;
  * blend shapes: one **morph target** per shape, their weights animated per frame;
  * anything else (muscles, a point cache): one morph target per frame, the
    posed mesh baked, the weights stepping from one frame's target to the next
    (linear in between, as point caches play).

- **Large wrinkles** as morph targets, one per wrinkle, the displacement at full
  height along the rest normals (``S_i N``), whose animated weights are the
  per-frame M(s) (the median over the wrinkle's vertices). Morph targets are added
  before skinning, so a skinned engine turns them with the bones.
- **Fine wrinkles** as wrinkle maps: the neutral normal map (each field at M(0) =
  r_fine, the material's ``normalTexture``) and each field at full depth
  (``wrinkle_normal_<k>``), with per-frame weights per field, in the engine
  convention of wrinkle maps (a mask per region, a weight per frame; here a region
  is a field): ``normal = neutral + sum_k w_k (full_k - neutral)``. The weights
  and the texture indices are in the glTF's ``extras.skinwrinkles``.

Positions are written in metres (glTF's unit) unless ``unit`` says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skinwrinkles.core.units import UNIT_TO_MM
from skinwrinkles.io.output import atomic_path

__all__ = ["AnimatedExport", "animated_gltf", "wrinkle_map_weights", "joint_locals"]


@dataclass
class AnimatedExport:
    """What :func:`animated_gltf` wrote.

    Attributes
    ----------
    path : Path
        The ``.glb``.
    times : (k,) ndarray
        The frames' times, seconds.
    motion : str
        ``"skin"``, ``"shapes"`` or ``"baked"``.
    targets : list of str
        The morph targets' names, in order (motion targets, then ``wrinkle:<name>``).
    wrinkle_weights : (k, j) ndarray
        Per frame, per large wrinkle: the morph weight M(s).
    fine_weights : (k, f) ndarray
        Per frame, per fine field: the wrinkle-map blend weight.
    vertex_of : (p,) int ndarray
        The rest-mesh vertex of each written vertex.
    info : dict
        Counts for the command's record.
    """

    path: Path
    times: np.ndarray
    motion: str
    targets: list = field(default_factory=list)
    wrinkle_weights: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    fine_weights: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    vertex_of: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    info: dict = field(default_factory=dict)


def wrinkle_map_weights(m_fine: np.ndarray, r_fine: float) -> np.ndarray:
    """Per field, the blend weight from the neutral wrinkle map to the full one.

    With the neutral map at M = r and the full one at M = 1, a field whose
    modulation is M blends by ``w = (M - r) / (1 - r)`` (0 at rest, 1 at full
    height, negative where the skin stretches and the wrinkle fades below rest).

    Parameters
    ----------
    m_fine : (f, n) ndarray
        M(s) of each fine field at each vertex (Equation 5).
    r_fine : float
        r of Equation 5 for the fine wrinkles, in [0, 1).

    Returns
    -------
    (f,) float64 ndarray
        The median weight of each field.

    Examples
    --------
    >>> wrinkle_map_weights(np.array([[0.5, 0.75, 1.0]]), 0.5).tolist()
    [0.5]
    """
    m = np.asarray(m_fine, dtype=np.float64)
    if m.ndim != 2:
        raise ValueError(f"m_fine must be (fields, vertices), got shape {m.shape}")
    if not 0.0 <= float(r_fine) < 1.0:
        raise ValueError(f"r_fine must lie in [0, 1), got {r_fine}")
    if m.shape[1] == 0:
        return np.zeros(len(m))
    return (np.median(m, axis=1) - r_fine) / (1.0 - r_fine)


def joint_locals(G: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Each joint's matrix relative to its parent: ``G_parent^-1 G_j`` (the root's own G).

    Parameters
    ----------
    G : (k, 4, 4) ndarray
        Global (world) matrices of the joints.
    parents : (k,) int ndarray
        Each joint's parent index, -1 for a root.

    Returns
    -------
    (k, 4, 4) float64 ndarray
        The local matrices a glTF node hierarchy takes.

    Examples
    --------
    >>> G = np.stack([np.eye(4), np.eye(4)]); G[:, 0, 3] = [1.0, 3.0]
    >>> joint_locals(G, np.array([-1, 0]))[:, 0, 3].tolist()
    [1.0, 2.0]
    """
    G = np.asarray(G, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    out = G.copy()
    has = parents >= 0
    out[has] = np.linalg.inv(G[parents[has]]) @ G[has]
    return out


def _trs(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translations (k, 3) and unit quaternions (k, 4, glTF's x, y, z, w) of rigid matrices."""
    from scipy.spatial.transform import Rotation
    q = Rotation.from_matrix(M[:, :3, :3]).as_quat()
    q[q[:, 3] < 0] *= -1.0                      # one hemisphere: no flips between frames
    return M[:, :3, 3].copy(), q


def _continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (frames, 4) with each sign chosen closest to the previous (shortest slerp)."""
    q = q.copy()
    for i in range(1, len(q)):
        if q[i] @ q[i - 1] < 0:
            q[i] *= -1.0
    return q


def animated_gltf(session, path: str | Path, times: np.ndarray, maps, unit: str = "m",
                  layout: dict | None = None, fine_normals: list | None = None,
                  carried_materials: list | None = None) -> AnimatedExport:
    """Write the scene's animation as one glTF: mesh once, motion, wrinkles as morphs and maps.

    Parameters
    ----------
    session : Session
        The scene's runtime (``skinwrinkles.session.Session``), animated.
    path : path-like
        The ``.glb`` to write (atomically).
    times : (k,) ndarray
        The frames' times, seconds, increasing.
    maps : Maps
        The wrinkle images (:class:`skinwrinkles.export.exporter.Maps`): base
        colour and the neutral normal map.
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates.
    layout : dict, optional
        The file's own UV layout (``FUV``, ``UV``) to split the mesh by.
    fine_normals : list of (s, s, 3) uint8 or float ndarray, optional
        Each fine field's normal map at full depth (``wrinkle_normal_<k>``).
    carried_materials : list of str, optional
        The material of each triangle of what ``part.select`` left out
        (``session.carried_mesh``): one primitive per material, sharing its vertices
        (default: one primitive, material ``unwrinkled``).

    Returns
    -------
    AnimatedExport
        What was written, with the per-frame weights.
    """
    import pygltflib as gl

    from skinwrinkles.export.glb import (GlbBuffers, carried_material, mean_rgb, png_bytes,
                                         unweld_seam, vertex_tangents)
    from skinwrinkles.mesh.geometry import split_at_seams, vertex_normals

    if unit not in UNIT_TO_MM:
        raise ValueError(f"unit must be one of {', '.join(UNIT_TO_MM)}, got {unit!r}")
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    if len(times) < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("times must be at least two increasing frame times")
    scale = 1.0 / UNIT_TO_MM[unit]
    s = session
    V0, F = np.asarray(s.V, np.float64), np.asarray(s.F, np.int64)
    N0 = vertex_normals(V0, F)
    rig = s.rig
    ws = s.wrinkles
    n = len(V0)

    # --- per-vertex arrays on the rest mesh, then split for the render mesh -------------
    per_vertex: dict[str, np.ndarray] = {"N": N0, "id": np.arange(n)}
    motion = "baked"
    if rig.kind == "skeleton":
        motion = "skin"
        per_vertex["W"] = np.asarray(rig.weights.toarray(), np.float64)
    elif rig.kind == "blendshapes":
        motion = "shapes"
    targets: list[tuple[str, np.ndarray]] = []
    if motion == "shapes":
        for name in rig.names:
            targets.append((name, np.asarray(rig.targets[name], np.float64)))
    elif motion == "baked":
        for i, t in enumerate(times):
            targets.append((f"frame_{i:04d}", s.deformed(float(t)) - V0))
    n_motion = len(targets)
    wnames = []
    if ws is not None:
        for j, w in enumerate(ws.wrinkles):
            amp = [0.0] * len(ws.wrinkles)
            amp[j] = 1.0
            targets.append((f"wrinkle:{w.name}", ws.displacement(amplitude=amp)[:, None] * N0))
            wnames.append(w.name)

    # per-frame values: motion weights, wrinkle weights M(s), fine-map weights
    k = len(times)
    mw = np.zeros((k, n_motion))
    wrinkle_w = np.zeros((k, len(wnames)))
    fine_w = []
    states = [s.state(float(t)) for t in times]
    for i, (t, st) in enumerate(zip(times, states)):
        if motion == "shapes":
            key = _sample(s, t)
            mw[i] = [float(key.shapes.get(name, 0.0)) for name in rig.names]
        elif motion == "baked":
            mw[i, i] = 1.0
        for j in range(len(wnames)):
            a = np.asarray(st.large_amplitude[j], np.float64)
            wrinkle_w[i, j] = float(np.median(a)) if a.size else 0.0
        if st.m_fine is not None and np.size(st.m_fine):
            fine_w.append(wrinkle_map_weights(st.m_fine, s.r_fine))
    fine_w = np.asarray(fine_w) if fine_w else np.zeros((k, 0))

    names = list(per_vertex)
    arrays = [per_vertex[a] for a in names] + [d for _, d in targets]
    if layout and "FUV" in layout:
        F2, vertex_of, uv_of = split_at_seams(F, layout["FUV"])
        V2, UV2 = V0[vertex_of], layout["UV"][uv_of]
        arrays = [a[vertex_of] for a in arrays]
    else:
        V2, F2, UV2, arrays = unweld_seam(V0, F, s.rest_space, None, arrays)
    split = dict(zip(names, arrays[:len(names)]))
    deltas = arrays[len(names):]
    N2 = split["N"]
    T2 = vertex_tangents(V2, F2, UV2, N2)

    # --- the glTF ----------------------------------------------------------------------
    buf = GlbBuffers()
    view, accessor = buf.view, buf.accessor

    attrs = gl.Attributes(POSITION=accessor(V2 * scale, gl.VEC3, gl.ARRAY_BUFFER, bounds=True),
                          NORMAL=accessor(N2, gl.VEC3, gl.ARRAY_BUFFER),
                          TANGENT=accessor(T2, gl.VEC4, gl.ARRAY_BUFFER),
                          TEXCOORD_0=accessor(np.c_[UV2[:, 0], 1.0 - UV2[:, 1]], gl.VEC2,
                                              gl.ARRAY_BUFFER))
    nodes: list = []
    skins: list = []
    skin_sets = 0
    carried = getattr(s, "carried_mesh", None)
    near = None
    if carried is not None:
        # what part.select left out follows the motion of its nearest body vertex (exactly
        # where it shares the file's vertex with the body), unwrinkled
        from scipy.spatial import cKDTree
        near = cKDTree(V0).query(np.asarray(carried.V, np.float64))[1]
    if motion == "skin":
        sk = rig.skeleton
        W_all = split["W"] if near is None else np.r_[split["W"], per_vertex["W"][near]]
        skin_sets = _skin_sets(W_all)
        J_all, W_all = _skin_columns(W_all, skin_sets)
        J, Wj = J_all[:len(V2)], W_all[:len(V2)]
        for q in range(skin_sets):
            setattr(attrs, f"JOINTS_{q}", accessor(J[:, 4 * q:4 * q + 4], gl.VEC4,
                                                   gl.ARRAY_BUFFER, comp=gl.UNSIGNED_SHORT))
            setattr(attrs, f"WEIGHTS_{q}", accessor(Wj[:, 4 * q:4 * q + 4], gl.VEC4,
                                                    gl.ARRAY_BUFFER))
    prim_targets = []
    for d in deltas:
        prim_targets.append({"POSITION": accessor(d * scale, gl.VEC3, gl.ARRAY_BUFFER,
                                                  bounds=True)})
    idx = accessor(F2.reshape(-1), gl.SCALAR, gl.ELEMENT_ARRAY_BUFFER, comp=gl.UNSIGNED_INT)
    extra_prims, c_names = [], []
    if carried is not None:
        cV = np.asarray(carried.V, np.float64)
        c_attrs = gl.Attributes(POSITION=accessor(cV * scale, gl.VEC3, gl.ARRAY_BUFFER,
                                                  bounds=True),
                                NORMAL=accessor(np.asarray(carried.N, np.float64), gl.VEC3,
                                                gl.ARRAY_BUFFER))
        if carried.UV is not None:
            cUV = np.asarray(carried.UV, np.float64)
            c_attrs.TEXCOORD_0 = accessor(np.c_[cUV[:, 0], 1.0 - cUV[:, 1]], gl.VEC2,
                                          gl.ARRAY_BUFFER)
        if motion == "skin":
            Jc, Wc = J_all[len(V2):], W_all[len(V2):]
            for q in range(skin_sets):
                setattr(c_attrs, f"JOINTS_{q}", accessor(Jc[:, 4 * q:4 * q + 4], gl.VEC4,
                                                         gl.ARRAY_BUFFER,
                                                         comp=gl.UNSIGNED_SHORT))
                setattr(c_attrs, f"WEIGHTS_{q}", accessor(Wc[:, 4 * q:4 * q + 4], gl.VEC4,
                                                          gl.ARRAY_BUFFER))
        # every primitive of a mesh has the same morph targets: the motion's, copied from the
        # nearest body vertex; the wrinkles' are zero (this part is not wrinkled)
        c_targets = []
        for j, (_, d) in enumerate(targets):
            cd = d[near] if j < n_motion else np.zeros((len(cV), 3))
            c_targets.append({"POSITION": accessor(cd * scale, gl.VEC3, gl.ARRAY_BUFFER,
                                                   bounds=True)})
        cF = np.asarray(carried.F)
        names = list(carried_materials) if carried_materials is not None else []
        if len(names) != len(cF):
            names = ["unwrinkled"] * len(cF)
        c_names = list(dict.fromkeys(names))
        for q, nm in enumerate(c_names):
            rows = np.flatnonzero(np.asarray([x == nm for x in names]))
            c_idx = accessor(cF[rows].reshape(-1), gl.SCALAR, gl.ELEMENT_ARRAY_BUFFER,
                             comp=gl.UNSIGNED_INT)
            extra_prims.append(gl.Primitive(attributes=c_attrs, indices=c_idx, material=1 + q,
                                            mode=gl.TRIANGLES, targets=c_targets or None))

    images = [gl.Image(bufferView=view(png_bytes(img)), mimeType="image/png", name=nm)
              for nm, img in [("base_color", maps.base_color), ("normal", maps.normal)]
              + [(f"wrinkle_normal_{q + 1}", im) for q, im in enumerate(fine_normals or [])]]
    textures = [gl.Texture(sampler=0, source=q, name=im.name) for q, im in enumerate(images)]
    pbr = gl.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=0.6,
                                  baseColorTexture=gl.TextureInfo(index=0))
    mat = gl.Material(name=s.scene.name, pbrMetallicRoughness=pbr,
                      normalTexture=gl.NormalMaterialTexture(index=1, scale=1.0))
    tnames = [nm for nm, _ in targets]
    mats = [mat]
    skin_rgb = mean_rgb(maps.base_color)
    for nm in c_names:   # skin, eyes and teeth in the renderer's colours, veils hidden
        factor, mode = carried_material(nm, skin_rgb)
        mats.append(gl.Material(name=nm, pbrMetallicRoughness=gl.PbrMetallicRoughness(
            baseColorFactor=factor, metallicFactor=0.0, roughnessFactor=0.6),
            alphaMode=mode))
    mesh = gl.Mesh(name=s.scene.name, weights=[0.0] * len(targets) or None,
                   extras={"targetNames": tnames} if tnames else None,
                   primitives=[gl.Primitive(attributes=attrs, indices=idx, material=0,
                                            mode=gl.TRIANGLES,
                                            targets=prim_targets or None)] + extra_prims)
    mesh_node = gl.Node(name=s.scene.name, mesh=0)
    nodes.append(mesh_node)
    samplers, channels = [], []
    t_acc = accessor(times, gl.SCALAR, bounds=True)
    if targets:
        wts = np.c_[mw, wrinkle_w]
        out = accessor(wts.reshape(-1), gl.SCALAR)
        samplers.append(gl.AnimationSampler(input=t_acc, output=out, interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(sampler=0, target=gl.AnimationChannelTarget(
            node=0, path="weights")))
    scene_nodes = [0]
    if motion == "skin":
        sk = rig.skeleton
        parents = np.asarray(sk.parents, np.int64)
        first = len(nodes)
        Gs = []
        for t in times:
            key = _sample(s, t)
            Gs.append(sk.global_matrices(key.rotations))
        Gs = np.asarray(Gs)                                     # (frames, bones, 4, 4)
        rest_G = np.linalg.inv(sk.rest_inv)
        local0 = joint_locals(rest_G, parents)
        for b, name in enumerate(sk.names):
            tr, q = _trs(local0[b:b + 1])
            nodes.append(gl.Node(name=name, translation=(tr[0] * scale).tolist(),
                                 rotation=q[0].tolist()))
        for b in range(len(sk.names)):
            kids = [int(first + c) for c in np.flatnonzero(parents == b)]
            if kids:
                nodes[first + b].children = kids
        # a static root joint (identity): the common root of the bones, and the joint that
        # holds the weight the library's skinning keeps at rest
        root_extra = len(nodes)
        nodes.append(gl.Node(name="skinwrinkles_root",
                             children=[int(first + b) for b in np.flatnonzero(parents < 0)]))
        scene_nodes.append(root_extra)
        ibm = np.concatenate([sk.rest_inv, np.eye(4)[None]], axis=0).copy()
        ibm[:, :3, 3] *= scale
        # glTF matrices are column-major: write each transposed
        ibm_acc = accessor(np.transpose(ibm, (0, 2, 1)).reshape(len(ibm), 16), gl.MAT4)
        skins.append(gl.Skin(joints=list(range(first, first + len(sk.names))) + [root_extra],
                             inverseBindMatrices=ibm_acc, name="skeleton"))
        mesh_node.skin = 0
        Ls = np.stack([joint_locals(G, parents) for G in Gs])   # (frames, bones, 4, 4)
        for b in range(len(sk.names)):
            tr, q = _trs(Ls[:, b])
            q = _continuous(q)
            for path_, data, kind in (("translation", tr * scale, gl.VEC3),
                                      ("rotation", q, gl.VEC4)):
                samplers.append(gl.AnimationSampler(input=t_acc, output=accessor(data, kind),
                                                    interpolation="LINEAR"))
                channels.append(gl.AnimationChannel(
                    sampler=len(samplers) - 1,
                    target=gl.AnimationChannelTarget(node=first + b, path=path_)))
    animations = [gl.Animation(name=s.scene.animation.preset or "animation",
                               samplers=samplers, channels=channels)] if channels else []
    extras = {"skinwrinkles": {
        "times_s": times.tolist(),
        "motion": motion,
        "large_wrinkles": wnames,
        "wrinkle_weights": wrinkle_w.tolist(),
        "fine": {"r_fine": float(s.r_fine),
                 "neutral_texture": 1,
                 "full_textures": [2 + q for q in range(len(fine_normals or []))],
                 "weights": fine_w.tolist(),
                 "blend": "normal = neutral + sum_k w_k (full_k - neutral)"},
    }}
    blob = buf.blob()
    g = gl.GLTF2(asset=gl.Asset(version="2.0", generator="skinwrinkles"), scene=0,
                 scenes=[gl.Scene(nodes=scene_nodes)], nodes=nodes, meshes=[mesh],
                 skins=skins, animations=animations, accessors=buf.accessors,
                 bufferViews=buf.views,
                 buffers=[gl.Buffer(byteLength=len(blob))], materials=mats,
                 textures=textures, images=images,
                 samplers=[gl.Sampler(magFilter=gl.LINEAR, minFilter=gl.LINEAR_MIPMAP_LINEAR,
                                      wrapS=gl.REPEAT, wrapT=gl.REPEAT)], extras=extras)
    g.set_binary_blob(blob)
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(b"".join(g.save_to_bytes()))
    info = {"motion": motion, "frames": int(k), "morph_targets": len(targets),
            "motion_targets": int(n_motion), "wrinkle_targets": len(wnames),
            "joints": len(skins[0].joints) if skins else 0, "skin_sets": int(skin_sets),
            "vertices_written": int(len(V2) + (0 if carried is None else len(carried.V))),
            "vertices": int(n), "carried_vertices": 0 if carried is None else len(carried.V)}
    return AnimatedExport(path=path, times=times, motion=motion, targets=tnames,
                          wrinkle_weights=wrinkle_w, fine_weights=fine_w,
                          vertex_of=np.asarray(split["id"], np.int64), info=info)


def _skin_sets(W: np.ndarray) -> int:
    """How many JOINTS_n/WEIGHTS_n sets of four the weights need (with the static root)."""
    Wx = np.c_[W, np.clip(1.0 - W.sum(axis=1), 0.0, None)]
    return (int(max(1, (Wx > 0).sum(axis=1).max())) + 3) // 4


def _skin_columns(W: np.ndarray, sets: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint ids and normalised weights, ``4 * sets`` per vertex, largest first.

    The column after the bones is the static root joint, which holds the weight the
    library's skinning keeps at rest (``1 - sum W``).
    """
    Wx = np.c_[W, np.clip(1.0 - W.sum(axis=1), 0.0, None)]
    order = np.argsort(-Wx, axis=1, kind="stable")
    J = order[:, :4 * sets]
    Wj = np.take_along_axis(Wx, J, axis=1)
    Wj = np.where(Wj > 0, Wj, 0.0)
    Wj /= Wj.sum(axis=1, keepdims=True)
    return np.where(Wj > 0, J, 0), Wj


def _sample(session, t: float):
    """The keyframe the session's animator samples at ``t`` (for the rig's channels)."""
    from skinwrinkles.motion.animation import sample
    spec = session.scene.animation
    return sample(session.keys, float(t), spec.interpolation, loop=bool(spec.loop))
