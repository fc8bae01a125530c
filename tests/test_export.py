"""export: glTF 2.0 / OBJ with the maps.

The .glb files are read back with pygltflib, not with trimesh (which writes them):
trimesh flips v on the way out and back on the way in, so reading with it would hide
a v-flip bug. Here the accessors' bytes are decoded by hand and checked against
glTF 2.0's conventions (metres, TEXCOORD_0 v = 1 - v ours, counter-clockwise triangles).
"""

import json

import numpy as np
import png
import pytest

from conftest import read_glb
from skinwrinkles.export.exporter import Maps, bake_maps, unweld_seam, write_gltf
from skinwrinkles.render.skin_color import skin_color

FINGER_SCENE = """
[scene]
name = "finger_export"
[part]
bundled = "finger"
[mapping]
method = "cylindrical"
[fine]
size = 64
[[field]]
name = "across"
[[field.vectors]]
near_uv = [0.5, 0.5]
angle = 0.0
magnitude = 0.6
[[field]]
name = "along"
[[field.vectors]]
near_uv = [0.5, 0.5]
angle = 90.0
magnitude = 0.4
[animation]
kind = "skeleton"
preset = "fist"
frames = 3
"""


def _image(g, blob, texture_index):
    """Decode the PNG of texture ``texture_index`` (embedded in a buffer view) with pypng."""
    img = g.images[g.textures[texture_index].source]
    assert img.mimeType == "image/png"
    view = g.bufferViews[img.bufferView]
    data = blob[(view.byteOffset or 0):(view.byteOffset or 0) + view.byteLength]
    w, h, rows, info = png.Reader(bytes=bytes(data)).read()
    assert info["bitdepth"] == 8
    return np.vstack([np.asarray(r, np.uint8) for r in rows]).reshape(h, w, info["planes"])


def _read_glb(path):
    """A .glb with one mesh of one triangle primitive: its arrays, material and images."""
    g, blob, out = read_glb(path)
    prim = g.meshes[0].primitives[0]
    assert out["N"] is not None and out["UV"] is not None
    assert g.accessors[prim.attributes.TEXCOORD_0].type == "VEC2"
    mat = g.materials[prim.material]
    out["material"] = mat
    out["base_color"] = _image(g, blob, mat.pbrMetallicRoughness.baseColorTexture.index)
    out["normal"] = _image(g, blob, mat.normalTexture.index)
    return out


def _face_normals_agree(V, F, N):
    """Share of vertices whose normal points the way its triangles (counter-clockwise) face."""
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    acc = np.zeros_like(V)
    for k in range(3):
        np.add.at(acc, F[:, k], fn)
    return float(np.mean(np.einsum("ij,ij->i", acc, N) > 0))


def test_gltf_accessors_hold_what_was_written(tmp_path):
    """One quad, every value known: positions in metres, normals, v = 1 - v, the triangles as
    given, and each texture the image that was meant, row 0 first (glTF's v = 0 is our v = 1)."""
    V = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 1.0], [20.0, 10.0, 2.0], [0.0, 10.0, 3.0]])   # mm
    F = np.array([[0, 1, 2], [0, 2, 3]])
    UV = np.array([[0.0, 0.1], [1.0, 0.2], [0.9, 0.7], [0.05, 0.95]])
    N = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.6, 0.8], [-0.6, 0.0, 0.8]])
    rows = np.linspace(0.0, 1.0, 4)
    base = np.zeros((4, 4, 3))
    base[..., 0] = rows[:, None]                        # red grows down the image rows
    base[..., 2] = rows[None, :]                        # blue along the columns
    normal = np.zeros((4, 4, 3))
    normal[..., 1] = 1.0 - rows[:, None]
    normal[..., 2] = 1.0
    maps = Maps(heights=[np.ones((4, 4))], height=np.ones((4, 4)), normal=normal,
                base_color=base, depth_px=1.0)
    write_gltf(tmp_path / "q.glb", V, F, UV, N, maps, unit="m", name="quad")
    r = _read_glb(tmp_path / "q.glb")
    np.testing.assert_allclose(r["V"], V * 1e-3, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(r["N"], N, atol=1e-6)
    np.testing.assert_allclose(r["UV"], np.c_[UV[:, 0], 1.0 - UV[:, 1]], atol=1e-6)
    assert r["F"].tolist() == F.tolist()
    assert _face_normals_agree(r["V"], r["F"], r["N"]) == 1.0
    to8 = lambda a: np.round(a * 255).astype(np.uint8)          # noqa: E731
    assert r["base_color"].shape == (4, 4, 3) and np.array_equal(r["base_color"], to8(base))
    assert r["normal"].shape == (4, 4, 3) and np.array_equal(r["normal"], to8(normal))
    mat = r["material"]
    assert mat.pbrMetallicRoughness.metallicFactor == 0.0
    assert mat.pbrMetallicRoughness.roughnessFactor == pytest.approx(0.6)
    assert not mat.doubleSided
    # millimetres when asked for
    write_gltf(tmp_path / "mm.glb", V, F, UV, N, maps, unit="mm")
    np.testing.assert_allclose(_read_glb(tmp_path / "mm.glb")["V"], V, rtol=1e-6)


def test_bake_maps_flat_skin_and_equation6():
    flat = np.ones((16, 16))
    m = bake_maps([flat, flat], "sum", 0.1, 0.2, skin_color(0.2, 0.3))
    np.testing.assert_allclose(m.normal[..., :2], 0.5)
    np.testing.assert_allclose(m.normal[..., 2], 1.0)
    np.testing.assert_allclose(m.base_color[3, 5], skin_color(0.2, 0.3))
    # a furrow tilts the normals on its two sides opposite ways along u
    h = flat.copy()
    h[:, 8] = 0.0
    n = bake_maps([h, flat], "sum", 0.1, 0.05, skin_color(0, 0)).normal
    assert n[4, 7, 0] > 0.55 and n[4, 9, 0] < 0.45


def test_unweld_seam_makes_every_triangle_continuous():
    # a cylinder strip: k columns around, u = angle / 2 pi wrapping at the last column
    k = 12
    ang = np.arange(k) / k
    V = np.concatenate([np.stack([np.cos(2 * np.pi * ang), np.sin(2 * np.pi * ang),
                                  np.full(k, z)], 1) for z in (0.0, 1.0)])
    UV = np.concatenate([np.stack([ang, np.full(k, v)], 1) for v in (0.0, 1.0)])
    F = []
    for i in range(k):
        j = (i + 1) % k
        F += [[i, j, k + j], [i, k + j, k + i]]
    F = np.array(F)
    N = V * [1, 1, 0]
    V2, F2, UV2, (N2,) = unweld_seam(V, F, UV, True, [N])
    span = UV2[F2][:, :, 0].max(1) - UV2[F2][:, :, 0].min(1)
    assert span.max() < 0.5
    assert len(V2) == len(V) + 2          # the two seam vertices at u = 0 are copied once
    np.testing.assert_allclose(V2[F2], V[F])     # same triangles in space
    np.testing.assert_allclose(N2[len(V):], N[[0, k]])
    # without a wrapping u nothing changes
    assert unweld_seam(V, F, UV, False)[0] is V


def test_gltf_of_the_forehead_loads_back_with_its_textures(tmp_path):
    from skinwrinkles.cli import main
    assert main(["export", "forehead", "--out", str(tmp_path), "--size", "64", "--quiet"]) == 0
    info = json.loads((tmp_path / "export.json").read_text())
    m = _read_glb(tmp_path / "wrinkled.glb")
    assert len(m["V"]) == info["vertices_written"] == info["vertices"]
    assert info["vertices"] > 1391                        # refined around the wrinkles
    assert m["material"].pbrMetallicRoughness.baseColorTexture is not None
    assert m["material"].normalTexture is not None
    assert m["base_color"].shape == (64, 64, 3) and m["normal"].shape == (64, 64, 3)
    # metres, and the forehead's size (about 14 cm across)
    ext = m["V"].max(0) - m["V"].min(0)
    assert 0.10 < ext[0] < 0.2
    assert len(m["F"]) == info["triangles"]
    assert _face_normals_agree(m["V"], m["F"], m["N"]) > 0.99
    np.testing.assert_allclose(np.linalg.norm(m["N"], axis=1), 1.0, atol=1e-5)
    # the texture coordinates come back as written: glTF's v runs down, ours up
    from skinwrinkles.scene import load_scene
    from skinwrinkles.viewer.model import ViewerModel
    vm = ViewerModel(load_scene("forehead"), texture_size=64, background=False)
    np.testing.assert_allclose(m["UV"], np.c_[vm.UV[:, 0], 1.0 - vm.UV[:, 1]], atol=1e-6)
    assert m["F"].tolist() == np.asarray(vm.F).tolist()
    vm.scrub(0.0)
    np.testing.assert_allclose(m["V"], np.asarray(vm.frame().V) * 1e-3, rtol=1e-6, atol=1e-8)
    # the embedded images are the ones written beside the mesh
    assert np.array_equal(m["normal"], np.asarray(_png_file(tmp_path / "normal.png")))
    assert np.array_equal(m["base_color"], np.asarray(_png_file(tmp_path / "base_color.png")))
    from PIL import Image
    h = np.asarray(Image.open(tmp_path / "height.png"))
    assert h.dtype == np.uint16 or Image.open(tmp_path / "height.png").mode.startswith("I")


def _png_file(path):
    w, h, rows, info = png.Reader(filename=str(path)).read()
    dtype = np.uint16 if info["bitdepth"] == 16 else np.uint8
    return np.vstack([np.asarray(r, dtype) for r in rows]).reshape(h, w, info["planes"])


def test_obj_export_with_mtl(tmp_path):
    from skinwrinkles.cli import main
    assert main(["export", "forehead", "--out", str(tmp_path), "--format", "obj", "--size", "32",
                 "--unit", "mm", "--quiet"]) == 0
    import trimesh
    m = trimesh.load(str(tmp_path / "wrinkled.obj"), process=False, maintain_order=True)
    info = json.loads((tmp_path / "export.json").read_text())
    assert len(m.vertices) == info["vertices_written"]
    mtl = (tmp_path / "wrinkled.mtl").read_text()
    assert "map_Kd base_color.png" in mtl and "norm normal.png" in mtl
    # Blender wires map_Bump with -bm as a Normal Map node of that strength (tests/test_blender.py)
    assert "map_Bump -bm 1.0 normal.png" in mtl.splitlines()
    assert not any(l.startswith("map_Bump") and "height" in l for l in mtl.splitlines())
    assert getattr(m.visual.material, "image", None) is not None   # map_Kd was found
    assert 100 < np.ptp(m.vertices[:, 0]) < 200                    # millimetres
    # OBJ's vt is v up, as ours: the written coordinates are the model's, unflipped
    text = (tmp_path / "wrinkled.obj").read_text().splitlines()
    vt = np.array([l.split()[1:3] for l in text if l.startswith("vt ")], float)
    from skinwrinkles.scene import load_scene
    from skinwrinkles.viewer.model import ViewerModel
    vm = ViewerModel(load_scene("forehead"), texture_size=32, background=False)
    np.testing.assert_allclose(vt, vm.UV, atol=1e-6)


@pytest.mark.slow
def test_animated_finger_exports_one_file_per_frame_when_asked(tmp_path):
    from skinwrinkles.cli import main
    scene = tmp_path / "finger.toml"
    scene.write_text(FINGER_SCENE)
    out = tmp_path / "out"
    assert main(["export", str(scene), "--out", str(out), "--quiet", "--per-frame"]) == 0
    info = json.loads((out / "export.json").read_text())
    assert info["animated"] and info["frames"] == 3
    meshes = [_read_glb(out / f"frame_{i:04d}.glb") for i in range(3)]
    assert all(len(m["V"]) == info["vertices_written"] for m in meshes)
    assert info["seam_duplicates"] > 0                        # cylindrical u
    assert np.abs(meshes[1]["V"] - meshes[0]["V"]).max() > 1e-3   # it moved (metres)
    for m in meshes:                                          # unwelded: no triangle spans the seam
        u = m["UV"][m["F"]][:, :, 0]
        assert (u.max(1) - u.min(1)).max() < 0.5
        assert m["F"].tolist() == meshes[0]["F"].tolist()
        assert np.array_equal(m["UV"], meshes[0]["UV"])
    from PIL import Image
    nrm = np.asarray(Image.open(out / "normal.png")).astype(float) / 255
    assert nrm[..., 0].std() > 0.005                          # fine furrows in the normal map
    # each frame carries its own fine wrinkles, modulated by that frame's shrinkage
    assert info["per_frame_maps"]
    tex = [m["normal"].astype(float) for m in meshes]
    assert np.abs(tex[1] - tex[0]).max() > 2                  # the fist changes the wrinkles
    h0 = np.asarray(Image.open(out / "frame_0000_height.png")).astype(float)
    h2 = np.asarray(Image.open(out / "frame_0002_height.png")).astype(float)
    np.testing.assert_allclose(h0, h2)                        # back at rest: same as frame 0


def test_bad_format_and_frames_are_usage_errors(tmp_path):
    from skinwrinkles.cli import main
    assert main(["export", "forehead", "--out", str(tmp_path), "--frames", "0"]) == 2
    with pytest.raises(SystemExit):
        main(["export", "forehead", "--out", str(tmp_path), "--format", "fbx"])


def _cube_with_seams():
    """A 2 mm cube (8 welded vertices, 12 triangles) whose six faces are six UV islands in a
    3 x 2 atlas (24 UV rows, per-corner FUV), the top half of the faces in material 'skin'."""
    V = np.array([[x, y, z] for x in (0, 2.0) for y in (0, 2.0) for z in (0, 2.0)])
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    F, FUV, UV = [], [], []
    for q, quad in enumerate(quads):
        ox, oy = (q % 3) / 3.0, (q // 3) / 2.0
        base = len(UV)
        UV += [[ox + 0.02, oy + 0.02], [ox + 0.31, oy + 0.02], [ox + 0.31, oy + 0.48],
               [ox + 0.02, oy + 0.48]]
        F += [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]]
        FUV += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    F = np.array(F)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    outward = np.einsum("ij,ij->i", fn, V[F].mean(1) - 1.0) > 0
    F[~outward] = F[~outward][:, ::-1]
    FUV = np.array(FUV)
    FUV[~outward] = FUV[~outward][:, ::-1]
    return V, F, np.array(UV), FUV


def _flat_maps(size=8):
    return Maps(heights=[np.ones((size, size))], height=np.ones((size, size)),
                normal=np.tile([0.5, 0.5, 1.0], (size, size, 1)),
                base_color=np.full((size, size, 3), 0.7), depth_px=1.0)


def test_gltf_split_at_seams_one_primitive_per_material_with_tangents(tmp_path):
    """FUV: the render mesh split at UV seams, UVs exactly the file's; one primitive per
    material with its name, the wrinkle maps on the selected one only; doubleSided kept;
    TANGENT unit, orthogonal to NORMAL, along +u, w = +1 (no mirrored island)."""
    from pygltflib import GLTF2

    from conftest import glb_accessor
    from skinwrinkles.mesh.geometry import split_at_seams, vertex_normals
    V, F, UV, FUV = _cube_with_seams()
    N = vertex_normals(V, F)
    faces = {"skin": np.arange(6), "eyes": np.arange(6, 12)}
    write_gltf(tmp_path / "c.glb", V, F, UV, N, _flat_maps(), name="cube", FUV=FUV,
               materials=faces, wrinkled=["skin"], double_sided=True)
    g = GLTF2().load_binary(str(tmp_path / "c.glb"))
    blob = g.binary_blob()
    assert len(g.meshes) == 1 and g.meshes[0].name == "cube" and g.nodes[0].name == "cube"
    prims = g.meshes[0].primitives
    assert [g.materials[p.material].name for p in prims] == ["skin", "eyes"]
    skin, eyes = (g.materials[p.material] for p in prims)
    assert skin.normalTexture is not None and skin.normalTexture.scale == 1.0
    assert skin.pbrMetallicRoughness.baseColorTexture is not None
    assert eyes.normalTexture is None and eyes.pbrMetallicRoughness.baseColorTexture is None
    assert skin.doubleSided and eyes.doubleSided
    a = prims[0].attributes
    assert all(getattr(p.attributes, k) == getattr(a, k) for p in prims
               for k in ("POSITION", "NORMAL", "TEXCOORD_0"))
    assert prims[1].attributes.TANGENT is None            # no normal map there: no tangents
    Fs, vertex_of, uv_of = split_at_seams(F, FUV)
    P, Nr, T, TC = (glb_accessor(g, blob, i) for i in (a.POSITION, a.NORMAL, a.TANGENT,
                                                        a.TEXCOORD_0))
    assert len(P) == 24 == len(vertex_of)                    # 8 welded -> 24 split vertices
    np.testing.assert_allclose(P, V[vertex_of] * 1e-3, rtol=1e-6)
    np.testing.assert_allclose(TC, np.c_[UV[uv_of, 0], 1 - UV[uv_of, 1]], atol=1e-6)
    got = np.concatenate([glb_accessor(g, blob, p.indices).reshape(-1, 3) for p in prims])
    assert got.tolist() == Fs[np.r_[faces["skin"], faces["eyes"]]].tolist()
    assert g.accessors[a.TANGENT].type == "VEC4"
    np.testing.assert_allclose(np.linalg.norm(T[:, :3], axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.einsum("ij,ij->i", T[:, :3], Nr), 0.0, atol=1e-6)
    assert set(np.unique(T[:, 3])) == {1.0}
    # xyz towards +u: each triangle's dP/du and its corners' tangents point the same way (not
    # along it: a cube corner's normal averages three faces, the tangent is orthogonal to it)
    uvs = UV[uv_of]
    for tri in Fs:
        p, t = P[tri], uvs[tri]
        J = np.c_[p[1] - p[0], p[2] - p[0]] @ np.linalg.inv(np.c_[t[1] - t[0], t[2] - t[0]])
        dpdu = J[:, 0] / np.linalg.norm(J[:, 0])               # the Jacobian's u column
        assert (T[tri, :3] @ dpdu > 0.5).all()


def test_vertex_tangents_handedness_flips_on_a_mirrored_island():
    from skinwrinkles.export.exporter import vertex_tangents
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    N = np.tile([0.0, 0, 1], (4, 1))
    T = vertex_tangents(V, F, V[:, :2], N)
    np.testing.assert_allclose(T, np.tile([1.0, 0, 0, 1], (4, 1)), atol=1e-12)
    M = vertex_tangents(V, F, np.c_[1 - V[:, 0], V[:, 1]], N)     # u mirrored
    np.testing.assert_allclose(M, np.tile([-1.0, 0, 0, -1], (4, 1)), atol=1e-12)
    Z = vertex_tangents(V, F, np.zeros((4, 2)), N)               # no UV area: still a frame
    np.testing.assert_allclose(np.linalg.norm(Z[:, :3], axis=1), 1.0)
    np.testing.assert_allclose(Z[:, :3] @ [0, 0, 1.0], 0.0, atol=1e-12)


def test_file_layout_keeps_the_files_uvs_materials_and_selection():
    from types import SimpleNamespace as NS

    from skinwrinkles.export.exporter import _file_layout
    V, F, UV, FUV = _cube_with_seams()
    body = NS(F=F, FUV=FUV, UV=UV, double_sided=True,
              groups={"material:skin": np.arange(6), "material:eyes": np.arange(6, 12),
                      "group:all": np.arange(12)})
    scene = NS(part=NS(select=["material:skin"]))
    lay = _file_layout(scene, NS(body=body, F=F))
    assert sorted(lay["materials"]) == ["eyes", "skin"] and lay["wrinkled"] == ["skin"]
    assert lay["FUV"] is not None and np.array_equal(lay["UV"], UV) and lay["double_sided"]
    # refined: the file's corners no longer match the triangles, so none of it is used
    refined = _file_layout(scene, NS(body=body, F=np.r_[F, F[:1]]))
    assert "FUV" not in refined and "materials" not in refined
    # a body of the old kind (no FUV, no groups): nothing but doubleSided off
    assert _file_layout(NS(part=NS()), NS(body=NS(F=F, UV=None), F=F)) == {"double_sided": False}


def test_an_atlas_of_a_closed_mesh_exports_with_its_charts_exactly(tmp_path):
    """The closed hand_arm, given an xatlas atlas (per-corner UVs), written as glTF: one
    vertex per atlas vertex, the atlas' UVs exactly, every triangle as it was."""
    from pygltflib import GLTF2

    from conftest import glb_accessor
    from skinwrinkles.mesh.geometry import split_at_seams, vertex_normals
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.texture.atlas import atlas_map
    p = load_part("hand_arm")
    V, F = np.asarray(p.V, float), np.asarray(p.F, np.int64)
    UV, FUV, rep = atlas_map(V, F, size=64, padding=1)
    write_gltf(tmp_path / "h.glb", V, F, UV, vertex_normals(V, F), _flat_maps(), FUV=FUV)
    g = GLTF2().load_binary(str(tmp_path / "h.glb"))
    blob = g.binary_blob()
    (prim,) = g.meshes[0].primitives
    P, TC = (glb_accessor(g, blob, i) for i in (prim.attributes.POSITION,
                                                prim.attributes.TEXCOORD_0))
    Fg = glb_accessor(g, blob, prim.indices).reshape(-1, 3)
    Fs, vertex_of, uv_of = split_at_seams(F, FUV)
    assert len(P) == len(UV) and rep.charts > 1             # one vertex per atlas vertex
    np.testing.assert_allclose(np.c_[TC[:, 0], 1 - TC[:, 1]], UV[uv_of], atol=1e-6)
    np.testing.assert_allclose(P[Fg], V[F] * 1e-3, rtol=1e-6, atol=1e-9)


def test_animated_finger_exports_one_animated_gltf(tmp_path):
    """By default an animation is one glTF (skin, wrinkle maps) with the baked map sequences."""
    from PIL import Image
    from skinwrinkles.cli import main
    scene = tmp_path / "finger.toml"
    scene.write_text(FINGER_SCENE)
    out = tmp_path / "out"
    assert main(["export", str(scene), "--out", str(out), "--quiet"]) == 0
    info = json.loads((out / "export.json").read_text())
    assert info["animated_gltf"] and info["motion"] == "skin" and info["frames"] == 3
    assert not list(out.glob("frame_*.glb"))
    assert sorted(p.name for p in out.glob("normal.0*.png")) == [
        "normal.0000.png", "normal.0001.png", "normal.0002.png"]
    n0, n1, n2 = (np.asarray(Image.open(out / f"normal.{i:04d}.png")).astype(float)
                  for i in range(3))
    assert np.abs(n1 - n0).max() > 2 and np.array_equal(n0, n2)    # the fist, then rest
    full = np.asarray(Image.open(out / "wrinkle_normal_1.png")).astype(float)
    neutral = np.asarray(Image.open(out / "wrinkle_normal_neutral.png")).astype(float)
    assert np.abs(full - neutral).max() > 2
