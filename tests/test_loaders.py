"""Mesh files read as they say: per-corner UVs, n-gons, encodings, glTF structure and compression."""

import numpy as np
import pygltflib
import pytest

from skinwrinkles.core.errors import MeshError
from skinwrinkles.io.meshes import load_mesh
from skinwrinkles.mesh.geometry import split_at_seams
from skinwrinkles.mesh.mesh import triangle_areas
from skinwrinkles.mesh.polygons import triangulate_polygon

# ------------------------------------------------------------------------------ OBJ


def _grid_obj(n=3, seam=True):
    """An n x n quad grid (n+1 vertices a side); with ``seam`` its right half has its own UVs,
    shifted by 2 in u (a UV seam down the middle, as a second UDIM tile)."""
    lines, vts = [], []
    for j in range(n + 1):
        for i in range(n + 1):
            lines.append(f"v {i} {j} 0")
    for j in range(n + 1):
        for i in range(n + 1):
            vts.append((i / n, j / n))
    half = n // 2
    extra = {}
    for j in range(n + 1):
        for i in range(half, n + 1):
            extra[(i, j)] = len(vts) + len(extra)
    vts += [(2 + i / n, j / n) for (i, j) in extra]
    text = "\n".join(lines) + "\n" + "".join(f"vt {u:.6f} {v:.6f}\n" for u, v in vts)
    text += "usemtl Left\n"
    faces_right = []
    for j in range(n):
        for i in range(n):
            c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
            vi = [b * (n + 1) + a + 1 for a, b in c]
            if seam and i >= half:
                ti = [extra[x] + 1 for x in c]
                faces_right.append("f " + " ".join(f"{a}/{b}" for a, b in zip(vi, ti)) + "\n")
            else:
                text += "f " + " ".join(f"{a}/{a}" for a in vi) + "\n"
    text += "usemtl Right\ng half right\n" + "".join(faces_right)
    return text, np.array(vts)


def test_quads_keep_their_corner_uvs_and_seams(tmp_path):
    text, vts = _grid_obj(4)
    p = tmp_path / "q.obj"
    p.write_text(text)
    m = load_mesh(p)
    assert m.F.shape == (32, 3) and m.n_vertices == 25
    assert m.has_seams and m.UV.shape == (len(vts), 2)
    np.testing.assert_array_equal(m.UV, vts.round(6))          # the file's numbers, unchanged
    assert sorted(m.groups) == ["group:half", "group:right", "material:Left", "material:Right"]
    assert len(m.groups["material:Left"]) == len(m.groups["material:Right"]) == 16
    # every corner's UV maps its own vertex: u (mod the tile) = x / 4, v = y / 4
    c = m.UV[m.FUV]
    np.testing.assert_allclose(np.mod(c[..., 0], 2.0) + (c[..., 0] >= 2) * 0, np.where(
        c[..., 0] >= 2, c[..., 0] - 2, c[..., 0]))
    np.testing.assert_allclose(np.where(c[..., 0] >= 2, c[..., 0] - 2, c[..., 0]),
                               m.V[m.F][..., 0] / 4, atol=1e-6)
    np.testing.assert_allclose(c[..., 1], m.V[m.F][..., 1] / 4, atol=1e-6)
    # the render mesh splits the 5 seam vertices only
    Fs, vertex_of, uv_of = split_at_seams(m.F, m.FUV)
    assert len(vertex_of) == 25 + 5


def test_obj_without_seams_gives_per_vertex_uvs(tmp_path):
    text, vts = _grid_obj(4, seam=False)
    p = tmp_path / "q.obj"
    p.write_text(text)
    m = load_mesh(p)
    assert not m.has_seams and m.UV.shape == (25, 2)
    np.testing.assert_allclose(m.UV, m.V[:, :2] / 4, atol=1e-6)


def test_concave_ngon_is_ear_clipped_not_fanned(tmp_path):
    # an arrow head: corner 3 is reflex; a fan from corner 0 would leave the polygon
    P = [(0, 0), (4, 0), (4, 4), (2, 1), (0, 4)]
    p = tmp_path / "n.obj"
    p.write_text("".join(f"v {x} {y} 0\n" for x, y in P) + "f 1 2 3 4 5\n")
    m = load_mesh(p)
    assert m.F.shape == (3, 3)
    x, y = np.array(P, float).T
    area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    assert triangle_areas(m.V, m.F).sum() == pytest.approx(area)     # no overlap, no gap
    e1 = m.V[m.F[:, 1]] - m.V[m.F[:, 0]]
    e2 = m.V[m.F[:, 2]] - m.V[m.F[:, 0]]
    assert (np.cross(e1, e2)[:, 2] > 0).all()                       # all wound as the polygon
    # the fan (0,1,2),(0,2,3),(0,3,4) would overlap: its areas sum past the polygon's
    fan = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4]])
    assert triangle_areas(m.V, fan).sum() > area + 1
    assert len(triangulate_polygon(np.c_[x, y, 0 * x])) == 3


def test_latin1_comment_and_bom_are_read(tmp_path):
    body = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    a = tmp_path / "latin.obj"
    a.write_bytes("# modelé par Hélène\n".encode("latin-1") + body.encode())
    b = tmp_path / "bom.obj"
    b.write_bytes(b"\xef\xbb\xbf" + body.encode())
    c = tmp_path / "utf8.obj"
    c.write_bytes("o tête\n".encode() + body.encode())
    for p in (a, b, c):
        m = load_mesh(p)
        assert m.F.tolist() == [[0, 1, 2]]
    assert "object:tête" in load_mesh(c).groups


@pytest.mark.parametrize("face, needle", [
    ("f 1/1 2/2 3/9", "texture coordinate index 9 is out of range"),
    ("f 1/1/1 2/2/1 3/3/4", "normal index 4 is out of range"),
    ("f 1/-7 2/2 3/3", "texture coordinate index -7"),
])
def test_vt_vn_out_of_range_is_one_line(tmp_path, face, needle):
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\n" + face + "\n")
    with pytest.raises(MeshError) as e:
        load_mesh(p)
    line = e.value.line()
    assert needle in line and str(p) in line and "line 8" in line and "\n" not in line


def test_gzipped_obj_reads_as_obj(tmp_path):
    import gzip
    text, vts = _grid_obj(2)
    p = tmp_path / "g.obj.gz"
    p.write_bytes(gzip.compress(text.encode()))
    m = load_mesh(p, unit="cm")
    assert m.F.shape == (8, 3) and m.V.max() == pytest.approx(20.0)

# ----------------------------------------------------------------------------- glTF


def _grid(n=3):
    u, v = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0))
    V = np.c_[u.ravel(), v.ravel(), np.zeros(u.size)]
    F = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            F += [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]]
    return V, np.array(F)


class _Doc:
    """A small glTF written with pygltflib: one binary buffer, accessors added as arrays."""

    def __init__(self):
        self.g = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0"), scene=0,
                                 scenes=[pygltflib.Scene(nodes=[])])
        self.blob = bytearray()
        self.g.buffers = [pygltflib.Buffer(byteLength=0)]

    def view(self, data: bytes, buffer=0, **ext) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        off = len(self.blob)
        self.blob += data
        self.g.bufferViews.append(pygltflib.BufferView(buffer=buffer, byteOffset=off,
                                                       byteLength=len(data), **ext))
        return len(self.g.bufferViews) - 1

    def accessor(self, a: np.ndarray, normalized=False, view=None, **kw) -> int:
        a = np.asarray(a)
        ct = {np.dtype(np.float32): 5126, np.dtype(np.uint32): 5125, np.dtype(np.uint16): 5123,
              np.dtype(np.int16): 5122, np.dtype(np.uint8): 5121}[a.dtype]
        typ = {1: "SCALAR", 2: "VEC2", 3: "VEC3"}[1 if a.ndim == 1 else a.shape[1]]
        bv = self.view(a.tobytes()) if view is None else view
        extra = {}
        if ct == 5126 and typ == "VEC3":
            extra = {"min": a.min(0).tolist(), "max": a.max(0).tolist()}
        self.g.accessors.append(pygltflib.Accessor(bufferView=bv, componentType=ct, count=len(a),
                                                   type=typ, normalized=normalized or None,
                                                   **extra, **kw))
        return len(self.g.accessors) - 1

    def mesh(self, prims, name=None, node_name=None, **node) -> int:
        self.g.meshes.append(pygltflib.Mesh(name=name, primitives=prims))
        self.g.nodes.append(pygltflib.Node(mesh=len(self.g.meshes) - 1, name=node_name, **node))
        self.g.scenes[0].nodes.append(len(self.g.nodes) - 1)
        return len(self.g.meshes) - 1

    def save(self, path):
        """The GLB, packed here (pygltflib's save_binary merges a meshopt fallback buffer
        into the BIN chunk, moving the views)."""
        import json
        import struct
        while len(self.blob) % 4:
            self.blob.append(0)
        self.g.buffers[0].byteLength = len(self.blob)
        js = json.dumps(json.loads(self.g.to_json())).encode()
        js += b" " * (-len(js) % 4)
        body = (struct.pack("<I4s", len(js), b"JSON") + js
                + struct.pack("<I4s", len(self.blob), b"BIN\0") + bytes(self.blob))
        path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
        return path


def _prim(pos, idx=None, uv=None, material=None, **kw):
    att = pygltflib.Attributes(POSITION=pos, TEXCOORD_0=uv)
    return pygltflib.Primitive(attributes=att, indices=idx, material=material, **kw)


def test_gltf_non_indexed_primitive_is_welded(tmp_path):
    V, F = _grid(3)
    d = _Doc()
    soup = V[F.ravel()].astype(np.float32)                 # every triangle its own 3 vertices
    d.mesh([_prim(d.accessor(soup), uv=d.accessor(soup[:, :2] / 3))], name="sheet")
    m = load_mesh(d.save(tmp_path / "s.glb"))
    assert m.n_vertices == len(V) and m.n_faces == len(F)
    np.testing.assert_allclose(np.sort(m.V, axis=0), np.sort(V * 1000, axis=0))   # metres
    from skinwrinkles.mesh.geometry import vertex_components
    assert vertex_components(m.F, m.n_vertices)[0] == 1    # one piece, not 18
    assert not m.has_seams and m.UV is not None
    np.testing.assert_allclose(m.UV[:, 0], m.V[:, 0] / 3000, atol=1e-6)
    np.testing.assert_allclose(m.UV[:, 1], 1 - m.V[:, 1] / 3000, atol=1e-6)   # v flipped


def test_gltf_two_primitives_sharing_accessors_and_material_groups(tmp_path):
    V, F = _grid(3)
    d = _Doc()
    d.g.materials = [pygltflib.Material(name="Skin"), pygltflib.Material(name="Lips")]
    pos = d.accessor(V.astype(np.float32))
    uv = d.accessor((V[:, :2] / 3).astype(np.float32))
    a = d.accessor(F[:10].ravel().astype(np.uint16))
    b = d.accessor(F[10:].ravel().astype(np.uint32))
    d.mesh([_prim(pos, a, uv, material=0), _prim(pos, b, uv, material=1)], name="face",
           node_name="Head")
    m = load_mesh(d.save(tmp_path / "two.glb"))
    assert m.n_vertices == len(V) and m.F.tolist() == F.tolist()
    assert m.groups["material:Skin"].tolist() == list(range(10))
    assert m.groups["material:Lips"].tolist() == list(range(10, len(F)))
    assert len(m.groups["mesh:face"]) == len(m.groups["node:Head"]) == len(F)


def test_gltf_sparse_position_moves_the_vertex(tmp_path):
    V, F = _grid(2)
    d = _Doc()
    base = d.accessor(V.astype(np.float32))
    d.g.accessors[base].sparse = pygltflib.Sparse(
        count=1, indices=pygltflib.AccessorSparseIndices(
            bufferView=d.view(np.array([4], np.uint16).tobytes()), componentType=5123),
        values=pygltflib.AccessorSparseValues(
            bufferView=d.view(np.array([1, 1, 0.5], np.float32).tobytes())))
    d.mesh([_prim(base, d.accessor(F.ravel().astype(np.uint16)))])
    m = load_mesh(d.save(tmp_path / "sp.glb"))
    np.testing.assert_allclose(m.V[4], [1000, 1000, 500])
    np.testing.assert_allclose(np.delete(m.V, 4, 0), np.delete(V, 4, 0) * 1000)


def test_gltf_texcoord_without_material_and_node_transforms(tmp_path):
    V, F = _grid(2)
    d = _Doc()
    pos = d.accessor(V.astype(np.float32))
    uv = d.accessor((V[:, :2] / 2).astype(np.float32))
    idx = d.accessor(F.ravel().astype(np.uint16))
    mi = d.mesh([_prim(pos, idx, uv)], name="m", node_name="A", translation=[0, 0, 1])
    d.g.nodes.append(pygltflib.Node(mesh=mi, name="B", scale=[2, 2, 2]))
    d.g.scenes[0].nodes.append(1)
    m = load_mesh(d.save(tmp_path / "t.glb"))
    assert m.UV is not None and m.n_faces == 2 * len(F) and m.n_vertices == 2 * len(V)
    a, b = m.groups["node:A"], m.groups["node:B"]
    np.testing.assert_allclose(m.V[np.unique(m.F[a])][:, 2], 1000)
    assert m.V[np.unique(m.F[b])][:, 0].max() == pytest.approx(4000)
    assert "mesh:m" in m.groups and not any(k.startswith("material:") for k in m.groups)


def test_gltf_quantized_attributes(tmp_path):
    V, F = _grid(2)
    d = _Doc()
    d.g.extensionsUsed = d.g.extensionsRequired = ["KHR_mesh_quantization"]
    q = (V * 100).astype(np.uint16)                     # integers, dequantized by the node scale
    qa = np.c_[q, np.zeros(len(q), np.uint16)].astype(np.uint16)[:, :3]
    uvq = np.round(V[:, :2] / 2 * 65535).astype(np.uint16)
    d.mesh([_prim(d.accessor(qa), d.accessor(F.ravel().astype(np.uint16)),
                  d.accessor(uvq, normalized=True))], scale=[0.01, 0.01, 0.01])
    m = load_mesh(d.save(tmp_path / "q.glb"))
    np.testing.assert_allclose(m.V, V * 1000, atol=1e-9)
    np.testing.assert_allclose(m.UV[:, 0], V[:, 0] / 2, atol=1 / 65535)
    assert m.UV[:, 0].max() == 1.0                          # 65535 normalized is exactly 1


def test_gltf_meshopt_compressed(tmp_path):
    mo = pytest.importorskip("meshoptimizer")
    V, F = _grid(4)
    V[:, 2] = 0.1 * V[:, 0] ** 2
    P = V.astype(np.float32)
    UV = (V[:, :2] / 4).astype(np.float32)
    idx = F.ravel().astype(np.uint32)
    d = _Doc()
    d.g.extensionsUsed = ["EXT_meshopt_compression"]
    d.g.extensionsRequired = ["EXT_meshopt_compression"]
    d.g.buffers.append(pygltflib.Buffer(byteLength=P.nbytes + UV.nbytes + idx.nbytes,
                                        extensions={"EXT_meshopt_compression":
                                                    {"fallback": True}}))

    def packed(raw: bytes, count: int, stride: int, mode: str, orig_len: int) -> int:
        v = d.view(raw)
        bv = d.g.bufferViews[v]
        bv.extensions = {"EXT_meshopt_compression": {
            "buffer": 0, "byteOffset": bv.byteOffset, "byteLength": bv.byteLength,
            "byteStride": stride, "count": count, "mode": mode}}
        bv.buffer, bv.byteOffset, bv.byteLength = 1, 0, orig_len
        if mode == "ATTRIBUTES":
            bv.byteStride = stride
        return v

    pv = packed(mo.encode_vertex_buffer(P), len(P), 12, "ATTRIBUTES", P.nbytes)
    tv = packed(mo.encode_vertex_buffer(UV), len(UV), 8, "ATTRIBUTES", UV.nbytes)
    iv = packed(mo.encode_index_buffer(idx, len(idx), len(P)), len(idx), 4, "TRIANGLES",
                idx.nbytes)
    pos = d.accessor(P, view=pv)
    uv = d.accessor(UV, view=tv)
    ia = d.accessor(idx, view=iv)
    d.mesh([_prim(pos, ia, uv)], name="packed")
    m = load_mesh(d.save(tmp_path / "mo.glb"))
    np.testing.assert_allclose(m.V, V * 1000, rtol=1e-6)
    canon = lambda T: sorted(tuple(np.roll(t, -int(np.argmin(t)))) for t in T.tolist())  # noqa
    assert canon(m.F) == canon(F)                          # the codec may rotate a triangle
    np.testing.assert_allclose(m.UV, np.c_[UV[:, 0], 1 - UV[:, 1]], atol=1e-7)


def test_gltf_draco_is_refused_in_one_line(tmp_path):
    V, F = _grid(1)
    d = _Doc()
    d.g.extensionsUsed = d.g.extensionsRequired = ["KHR_draco_mesh_compression"]
    pr = _prim(d.accessor(V.astype(np.float32)), d.accessor(F.ravel().astype(np.uint16)),
               extensions={"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {}}})
    d.mesh([pr])
    p = d.save(tmp_path / "draco.glb")
    with pytest.raises(MeshError) as e:
        load_mesh(p)
    line = e.value.line()
    assert "KHR_draco_mesh_compression" in line and str(p) in line and "without Draco" in line
    assert "\n" not in line


def test_ict_head_loads_as_the_file_says():
    import gzip
    from pathlib import Path
    p = Path("/work/shared/data/ict-facekit/generic_neutral_mesh.obj.gz")
    if not p.exists():
        pytest.skip("ICT-FaceKit data not present")
    m = load_mesh(p, unit="cm")
    text = gzip.open(p, "rt").read().splitlines()
    nv = sum(1 for s in text if s.startswith("v "))
    vt = np.array([s.split()[1:3] for s in text if s.startswith("vt ")], dtype=float)
    assert m.n_vertices == nv == 26719
    assert m.has_seams and np.array_equal(m.UV, vt)             # every vt, unchanged
    assert len([k for k in m.groups if k.startswith("material:")]) == 12
    # no zero-area UV triangle the file does not have, and the UVs span the 7 tiles
    a = triangle_areas(m.UV, m.FUV)
    assert (a > 0).mean() > 0.999
    assert set(np.floor(m.UV[:, 0]).astype(int)) <= set(range(7))


def test_gltf_morph_targets_and_several_meshes_are_listed(tmp_path):
    from skinwrinkles.commands.inspect import inspect_mesh
    V, F = _grid(2)
    d = _Doc()
    pos = d.accessor(V.astype(np.float32))
    idx = d.accessor(F.ravel().astype(np.uint16))
    delta = d.accessor(np.tile(np.float32([0, 0, 0.01]), (len(V), 1)))
    head = _prim(pos, idx, targets=[pygltflib.Attributes(POSITION=delta)])
    d.mesh([head], name="head", node_name="Head")
    d.g.meshes[0].extras = {"targetNames": ["browRaise"]}
    d.mesh([_prim(pos, idx)], name="eyes", node_name="Eyes", translation=[0, 0, 0.5])
    r = inspect_mesh(d.save(tmp_path / "m.glb"))
    assert r["morph_targets"] == {"head": ["browRaise"], "eyes": []}
    names = {p["select"] for p in r["parts"]}
    assert {"mesh:head", "mesh:eyes", "node:Head", "node:Eyes"} <= names
    assert r["triangles"] == 2 * len(F) and r["vertices"] == 2 * len(V)   # eyes not welded on
