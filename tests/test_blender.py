"""Our OBJ + MTL and our GLB, imported by Blender itself (``bpy``, headless), wire the wrinkle
normal map: Principled BSDF Normal <- Normal Map node (strength 1) <- Image Texture of our
``normal.png``; and a Cycles frame of each (CPU, 8 samples, 128 x 128) is not blank.

Blender runs in a subprocess (``tools/blender_check.py``), so that its global state and its
numpy use stay out of the test process. ``bpy`` comes from PyPI (``pip install bpy``, Python
3.11; ``tools/setup.sh test`` installs it); without it the test is skipped.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("bpy") is None,
    reason="bpy (Blender as a Python module) is not installed: pip install bpy "
           "(Python 3.11; tools/setup.sh test installs it)")


def _lit_share(path):
    """Share of the render's pixels brighter than the black background, and their spread."""
    from PIL import Image
    img = np.asarray(Image.open(path).convert("RGB")).astype(float)
    assert img.shape == (128, 128, 3)
    return float((img.mean(-1) > 10).mean()), float(img.std())


def _blender(meshes, normal, out):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "blender_check.py"),
                          *map(str, meshes), "--normal", str(normal), "--render-dir", str(out)],
                         capture_output=True, text=True, timeout=600, env=env, cwd=out.parent)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def _gltf_axes(a):
    """Blender's Z-up coordinates back to glTF's Y-up (its importer maps (x, y, z) to
    (x, -z, y))."""
    a = np.asarray(a, float)
    return np.c_[a[:, 0], a[:, 2], -a[:, 1]]


def _blender_tangents(npz, ours_T, ours_key, key):
    """Blender's per-loop MikkTSpace tangents next to ours: (cosines, our w, Blender's sign)."""
    from scipy.spatial import cKDTree
    d = np.load(npz)
    dist, j = cKDTree(ours_key).query(key(d))
    assert dist.max() < 1e-5                                # every loop found its vertex
    ours = ours_T[j]
    bt = _gltf_axes(d["tangent"])
    cos = np.einsum("ij,ij->i", ours[:, :3], bt) / np.linalg.norm(bt, axis=1)
    return cos, ours[:, 3], d["sign"]


def test_blender_wires_our_normal_map_and_renders(tmp_path):
    from skinwrinkles.cli import main
    for fmt in ("gltf", "obj"):
        assert main(["export", "forehead", "--out", str(tmp_path / fmt), "--format", fmt,
                     "--size", "32", "--quiet"]) == 0
    meshes = [tmp_path / "obj" / "wrinkled.obj", tmp_path / "gltf" / "wrinkled.glb"]
    res = _blender(meshes, tmp_path / "gltf" / "normal.png", tmp_path / "render")
    for mesh in meshes:
        r = res[str(mesh)]
        assert len(r["objects"]) == 1 and len(r["materials"]) == 1, r
        (mat,) = r["materials"].values()
        assert mat["normal_input"] == "NORMAL_MAP", (mesh.name, mat)
        assert mat["strength"] == pytest.approx(1.0), (mesh.name, mat)
        assert mat["image_matches"], (mesh.name, mat)      # the pixels of our normal.png
        lit, spread = _lit_share(r["render"])
        assert 0.03 < lit < 0.97 and spread > 10, (mesh.name, lit, spread)
    # our TANGENT is Blender's own MikkTSpace tangent of the same mesh, handedness included
    from conftest import glb_accessor, read_glb
    g, blob, m = read_glb(meshes[1])
    T = glb_accessor(g, blob, g.meshes[0].primitives[0].attributes.TANGENT)
    npz = tmp_path / "render" / "wrinkled_glb_forehead_tangents.npz"
    cos, w, sign = _blender_tangents(npz, T, m["V"],
                                     lambda d: _gltf_axes(d["co"])[d["vertex"]])
    assert np.percentile(cos, 1) > 0.999 and (w == sign).all()
    # glTF says a normal texture is data; Blender's OBJ importer leaves it sRGB (the MTL
    # cannot say otherwise: its comment tells the artist)
    assert res[str(meshes[1])]["materials"]["forehead"]["colorspace"] == "Non-Color"


def test_a_skinned_export_is_framed_without_the_bone_shapes(tmp_path):
    # Blender's glTF importer adds an Icosphere as the bones' display shape: not one of
    # the file's meshes, and counted in the framing it left the finger 4 pixels of 16,384
    from skinwrinkles.cli import main
    assert main(["export", "finger", "--out", str(tmp_path / "x"), "--frames", "2",
                 "--size", "32", "--quiet"]) == 0
    glb = tmp_path / "x" / "wrinkled.glb"
    r = _blender([glb], tmp_path / "x" / "wrinkle_normal_neutral.png", tmp_path / "render")[str(glb)]
    assert r["objects"] == ["finger"], r["objects"]
    lit, spread = _lit_share(r["render"])
    assert lit > 0.05 and spread > 10, (lit, spread)


def test_blender_reads_our_seams_and_materials(tmp_path):
    """A cube of six UV islands (per-corner UVs) and two materials: Blender gets the 24 split
    vertices, both material names, the wrinkle normal map on 'skin' only, and each
    material's loops carry exactly our UVs (Blender's v is ours: its importer undoes glTF's)."""
    from skinwrinkles.export.exporter import Maps, write_gltf
    from skinwrinkles.io.output import save_png8
    from skinwrinkles.mesh.geometry import vertex_normals
    from test_export import _cube_with_seams
    V, F, UV, FUV = _cube_with_seams()
    V = V * 50.0                                              # a 10 cm cube
    mirrored = FUV[[0, 1]]                                    # face 0's island, u mirrored
    UV = UV.copy()
    rows = np.unique(mirrored)
    UV[rows, 0] = UV[rows, 0].min() + UV[rows, 0].max() - UV[rows, 0]
    nrm = np.zeros((16, 16, 3))
    nrm[..., 0] = 0.5 + 0.3 * np.sin(np.arange(16) / 2.0)[None, :]
    nrm[..., 1], nrm[..., 2] = 0.5, 0.9
    maps = Maps(heights=[np.ones((16, 16))], height=np.ones((16, 16)), normal=nrm,
                base_color=np.full((16, 16, 3), 0.7), depth_px=1.0)
    save_png8(tmp_path / "normal.png", nrm)
    faces = {"skin": np.arange(6), "eyes": np.arange(6, 12)}
    write_gltf(tmp_path / "cube.glb", V, F, UV, vertex_normals(V, F), maps, name="cube",
               FUV=FUV, materials=faces, wrinkled=["skin"])
    res = _blender([tmp_path / "cube.glb"], tmp_path / "normal.png", tmp_path / "render")
    r = res[str(tmp_path / "cube.glb")]
    assert r["vertices"] == 24 and r["triangles"] == 12
    assert sorted(r["materials"]) == ["eyes", "skin"]
    skin, eyes = r["materials"]["skin"], r["materials"]["eyes"]
    assert skin["normal_input"] == "NORMAL_MAP" and skin["strength"] == pytest.approx(1.0)
    assert skin["image_matches"] and skin["colorspace"] == "Non-Color"
    assert eyes["normal_input"] is None
    # handedness: w = -1 on the mirrored island only, as Blender's bitangent sign says
    from skinwrinkles.export.exporter import vertex_tangents
    from skinwrinkles.mesh.geometry import split_at_seams
    Fs, vertex_of, uv_of = split_at_seams(F, FUV)
    T = vertex_tangents(V[vertex_of], Fs, UV[uv_of], vertex_normals(V, F)[vertex_of])
    cos, w, sign = _blender_tangents(tmp_path / "render" / "cube_glb_cube_tangents.npz", T,
                                     UV[uv_of], lambda d: d["uv"])
    assert (w == sign).all() and (sign == -1).sum() == 6 and (cos > 0.999).all()
    for name, fs in faces.items():
        rows = lambda a: a[np.lexsort(np.round(a, 5).T[::-1])]     # noqa: E731 (as a set of rows)
        ours = rows(UV[FUV[fs]].reshape(-1, 2))
        got = rows(np.asarray(r["loop_uvs"][name]))
        np.testing.assert_allclose(got, ours, atol=1e-6)


def test_the_addon_plays_the_wrinkles_with_the_timeline(tmp_path):
    """The add-on, installed from the zip the command writes, imports an animated export of a
    face, keys the wrinkle-map weights at the exported frames and the wrinkle shape keys play:
    two frames of the expression differ in the weights, the shape keys and the forehead."""
    from PIL import Image
    from skinwrinkles.cli import main
    assert main(["blender-addon", "--out", str(tmp_path / "addon")]) == 0
    assert main(["export", "face_makehuman", "--out", str(tmp_path / "exp"), "--frames", "5",
                 "--size", "128", "--quiet"]) == 0
    (tmp_path / "renders").mkdir()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "blender_addon_check.py"),
                          str(tmp_path / "addon" / "skinwrinkles_wrinkles.zip"),
                          str(tmp_path / "exp" / "wrinkled.glb"),
                          "--render-dir", str(tmp_path / "renders")],
                         capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    rep = json.loads(run.stdout.strip().splitlines()[-1])
    assert rep["feeds_normal"] == "skinwrinkles normal map"
    assert rep["weight_nodes"] == ["skinwrinkles w1", "skinwrinkles w2"]
    (a, ra), (b, rb) = sorted(rep["frames"].items())
    for r in (ra, rb):      # Blender plays the keyed weights: the export's, at its frames
        np.testing.assert_allclose(r["weights"], r["exported_weights"], atol=1e-6)
    assert max(abs(x - y) for x, y in zip(ra["weights"], rb["weights"])) > 1e-3
    keys = [k for k in ra["wrinkle_keys"] if k.startswith("wrinkle:forehead")]
    assert keys and all(rb["wrinkle_keys"][k] > ra["wrinkle_keys"][k] + 0.01 for k in keys)
    img = [np.asarray(Image.open(r["render"]).convert("L")).astype(float) for r in (ra, rb)]
    top = slice(0, img[0].shape[0] // 3)             # the forehead, in the top third
    assert np.abs(img[1][top] - img[0][top]).mean() > 1.0


def test_files_written_by_blenders_exporter_drive_the_wrinkles(tmp_path):
    """A bending finger (two bones, weights) and a patch with two shape keys, written by
    Blender's own glTF exporter (tools/blender_make_rig.py), played with kind = "file":
    s > 0 on the inner side of the bent joint, < 0 on the outer side; the shape keys'
    weights squeeze (s > 0) and then stretch (s < 0) the patch across its wrinkles."""
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session import Session
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "blender_make_rig.py"),
                          str(tmp_path)], capture_output=True, text=True, timeout=600, env=env)
    assert run.returncode == 0, run.stderr[-2000:]
    field = ('[[field]]\nname = "across"\nkind = "vector"\n[[field.vectors]]\n'
             'near_uv = [0.5, 0.5]\nangle = 90.0\nmagnitude = 0.5\n'
             '[[field]]\nname = "b"\nkind = "vector"\n[[field.vectors]]\n'
             'near_uv = [0.5, 0.5]\nangle = 90.0\nmagnitude = 0.5\n')

    def session(mesh):
        (tmp_path / f"{mesh}.toml").write_text(
            f'[scene]\nname = "{mesh}"\n[part]\nmesh = "{mesh}.glb"\nunit = "m"\n'
            # Blender's z up is glTF's y: the strip lies in glTF's xz plane; u along x
            f'[mapping]\nmethod = "planar"\naxis = [0.0, 1.0, 0.0]\nup = [0.0, 0.0, 1.0]\n'
            f'{field}[fine]\nsize = 32\n'
            '[animation]\nkind = "file"\nframes = 25\n')
        return Session(load_scene(tmp_path / f"{mesh}.toml"), size=32)

    s = session("finger")
    assert s.rig.kind == "file"
    V, P = s.V, s.deformed(0.5)
    c = V[np.argmin(np.abs(V[:, 0] - 20.0) + np.abs(V[:, 1:]).sum(1))]    # the joint (x = 20 mm)
    tip = np.argmax(V[:, 0])
    d = P[tip] - V[tip]
    d -= d @ (V[tip] - c) / np.linalg.norm(V[tip] - c) ** 2 * (V[tip] - c)
    side = (V - c) @ (d / np.linalg.norm(d))           # > 0: the side the finger bends to
    joint = np.abs(V[:, 0] - 20.0) < 3.0
    s1 = s.state(0.5).s_fine[0]
    assert np.median(s1[joint & (side > 3.0)]) > 0.05
    assert np.median(s1[joint & (side < -3.0)]) < -0.05
    p = session("patch")
    mid = np.abs(p.V[:, 0] - 10.0) < 8.0
    assert np.median(p.state(0.5).s_fine[0][mid]) == pytest.approx(0.2, abs=0.02)
    assert np.median(p.state(1.0).s_fine[0][mid]) == pytest.approx(-0.2, abs=0.02)
