"""One animated glTF: read back with pygltflib and played by an independent evaluator.

The evaluator below follows the glTF 2.0 specification only (node TRS, the
hierarchy, joint matrices = global x inverse bind, skinning after morphing),
so a frame of the file equals the library's frame without sharing its code.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skinwrinkles.export.animated import animated_gltf, joint_locals, wrinkle_map_weights
from skinwrinkles.export.exporter import bake_maps
from skinwrinkles.scene import load_scene
from skinwrinkles.session import Session

pygltflib = pytest.importorskip("pygltflib")


def read(g, i):
    acc = g.accessors[i]
    bv = g.bufferViews[acc.bufferView]
    blob = g.binary_blob()
    dt = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}[acc.componentType]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    a = np.frombuffer(blob, dtype=dt, count=acc.count * width,
                      offset=(bv.byteOffset or 0) + (acc.byteOffset or 0))
    return a.reshape(acc.count, width) if width > 1 else a


def play(path, frame: int, wrinkles: bool = True):
    """Positions (metres) of the file's mesh at sampled frame ``frame``."""
    g = pygltflib.GLTF2().load(str(path))
    mesh = g.meshes[0]
    prim = mesh.primitives[0]
    V = read(g, prim.attributes.POSITION).astype(np.float64)
    names = (mesh.extras or {}).get("targetNames", [])
    trs = {i: [np.array(n.translation or [0, 0, 0], float),
               np.array(n.rotation or [0, 0, 0, 1], float)] for i, n in enumerate(g.nodes)}
    weights = np.zeros(len(prim.targets or []))
    for ch in (g.animations[0].channels if g.animations else []):
        out = read(g, g.animations[0].samplers[ch.sampler].output).astype(np.float64)
        node, what = ch.target.node, ch.target.path
        if what == "weights":
            weights = out.reshape(-1, len(weights))[frame]
        else:
            trs[node][0 if what == "translation" else 1] = out[frame]
    for w, name, t in zip(weights, names, prim.targets or []):
        if wrinkles or not name.startswith("wrinkle:"):
            V = V + w * read(g, t["POSITION"]).astype(np.float64)
    if not g.skins:
        return V
    parent = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}

    def world(i):
        M = np.eye(4)
        M[:3, :3] = Rotation.from_quat(trs[i][1]).as_matrix()
        M[:3, 3] = trs[i][0]
        return world(parent[i]) @ M if i in parent else M

    skin = g.skins[0]
    ibm = read(g, skin.inverseBindMatrices).astype(np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)
    Jm = np.stack([world(j) @ b for j, b in zip(skin.joints, ibm)])
    out = np.zeros_like(V)
    Vh = np.c_[V, np.ones(len(V))]
    q = 0
    while getattr(prim.attributes, f"JOINTS_{q}", None) is not None:
        J = read(g, getattr(prim.attributes, f"JOINTS_{q}")).astype(np.int64)
        W = read(g, getattr(prim.attributes, f"WEIGHTS_{q}")).astype(np.float64)
        for c in range(4):
            out += W[:, c:c + 1] * np.einsum("nij,nj->ni", Jm[J[:, c]], Vh)[:, :3]
        q += 1
    return out


def export(name, tmp_path, size=64, frames=24):
    s = Session(load_scene(name), size=size)
    hs = s.heights() or [np.ones((size, size))] * 2
    maps = bake_maps(hs, "sum", 0.08, 0.5, s.scene.skin.rgb(), wrap_u=s.rest_space.wrap_u)
    times = np.linspace(0.0, s.duration, frames)
    return s, animated_gltf(s, tmp_path / "a.glb", times, maps), times


@pytest.mark.parametrize("name", ["finger", "face"])
def test_frame_12_of_the_file_is_the_librarys(name, tmp_path):
    s, rep, times = export(name, tmp_path)
    assert rep.motion == ("skin" if name == "finger" else
                          {"muscles": "baked", "blendshapes": "shapes"}.get(s.rig.kind, "baked"))
    for frame in (0, 12, 23):
        got = play(rep.path, frame, wrinkles=False)
        want = s.deformed(float(times[frame]))[rep.vertex_of] / 1000.0
        assert np.abs(got - want).max() < 1e-5, frame       # metres
    # with the wrinkle morph targets at their M(s): the library's displaced frame, to
    # within the difference between rest and posed normals and the per-vertex M
    st = s.state(float(times[12]))
    full = play(rep.path, 12)
    dev = np.abs(full - st.V[rep.vertex_of] / 1000.0).max()
    depth = max([w.depth for w in s.wrinkles.wrinkles], default=0.0) if s.wrinkles else 0.0
    assert dev < 1e-5 + 0.5 * depth / 1000.0


def test_the_hand_has_one_skin_and_named_wrinkle_targets(tmp_path):
    s, rep, times = export("hand", tmp_path, frames=6)
    g = pygltflib.GLTF2().load(str(rep.path))
    assert len(g.meshes) == 1 and len(g.animations) == 1 and len(g.skins) == 1
    assert [g.nodes[j].name for j in g.skins[0].joints[:-1]] == list(s.rig.skeleton.names)
    names = g.meshes[0].extras["targetNames"]
    assert names == [f"wrinkle:{w.name}" for w in s.wrinkles.wrinkles]
    got = play(rep.path, 3, wrinkles=False)
    np.testing.assert_allclose(got, s.deformed(float(times[3]))[rep.vertex_of] / 1000.0,
                               atol=1e-5)


def test_face_wrinkles_deepen_and_fade_in_the_weights(tmp_path):
    s, rep, times = export("face", tmp_path, frames=9)
    g = pygltflib.GLTF2().load(str(rep.path))
    w = np.asarray(g.extras["skinwrinkles"]["wrinkle_weights"])
    assert w.shape == (9, len(s.wrinkles.wrinkles))
    assert np.ptp(w, axis=0).max() > 0.05            # M(s) changes with the expression
    np.testing.assert_allclose(w, rep.wrinkle_weights, atol=1e-12)
    fine = np.asarray(g.extras["skinwrinkles"]["fine"]["weights"])
    assert fine.shape == (9, len(s.mesh_fields)) and np.ptp(fine) > 0.0
    assert abs(fine[0]).max() < 1e-9                 # at rest: the neutral map


def test_wrinkle_map_weights_and_locals():
    assert wrinkle_map_weights(np.array([[0.5, 0.5], [1.0, 1.0]]), 0.5).tolist() == [0.0, 1.0]
    with pytest.raises(ValueError):
        wrinkle_map_weights(np.zeros(3), 0.5)
    rng = np.random.default_rng(0)
    G = np.stack([np.eye(4)] * 3)
    G[:, :3, :3] = Rotation.random(3, random_state=1).as_matrix()
    G[:, :3, 3] = rng.normal(size=(3, 3))
    parents = np.array([-1, 0, 1])
    L = joint_locals(G, parents)
    np.testing.assert_allclose(L[0] @ L[1] @ L[2], G[2], atol=1e-12)
