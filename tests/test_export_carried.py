"""What ``part.select`` left out is exported in the colours the renderer draws it with:
the back of the head in the skin colour of Equation 6 (no white edge at the border),
eyes and teeth in their reflectances, see-through layers masked out; a re-exported glTF
keeps its own materials."""

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skinwrinkles.export.glb import carried_material, srgb_to_linear
from skinwrinkles.render.skin_color import MATERIAL_ALBEDO, MATERIAL_KINDS, SkinColor

ROOT = Path(__file__).resolve().parents[1]

SCENE = """
[scene]
name = "mask"
seed = 1
[part]
mesh = "mask.obj"
unit = "mm"
select = ["material:M_Face"]
[mapping]
method = "planar"
[skin]
melanin = 0.4
[large]
[[large.wrinkles]]
name = "fold"
control = [[0.15, 0.5], [0.4, 0.55], [0.6, 0.55], [0.85, 0.5]]
depth = 1.2
width = 2.5
r = 1.0
"""


def mask_obj(path: Path) -> None:
    """A skin patch (M_Face, selected) with an eyeball in front of it (M_ScleraLeft), a
    see-through shell round the eyeball (M_EyeOcclusion) and a strip of skin below
    (M_BackHead): the ICT head's kinds of carried part, small."""
    import trimesh
    n = 30
    x, y = np.meshgrid(np.linspace(-20, 20, n), np.linspace(-20, 20, n))
    z = 4.0 * np.exp(-(x ** 2 + y ** 2) / 400.0)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    patch = np.concatenate([np.c_[a, a + 1, a + n + 1], np.c_[a, a + n + 1, a + n]])
    strip_V = np.array([[-20, -30, 0], [20, -30, 0], [20, -21, 0], [-20, -21, 0]], float)
    eye = trimesh.creation.icosphere(subdivisions=2, radius=5.0)
    shell = trimesh.creation.icosphere(subdivisions=1, radius=5.5)
    parts = [("M_Face", np.c_[x.ravel(), y.ravel(), z.ravel()], patch),
             ("M_BackHead", strip_V, np.array([[0, 1, 2], [0, 2, 3]])),
             ("M_ScleraLeft", eye.vertices + [8.0, 8.0, 12.0], eye.faces),
             ("M_EyeOcclusion", shell.vertices + [8.0, 8.0, 12.0], shell.faces)]
    lines, off = [], 0
    for _, P, _ in parts:
        lines += [f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in P]
    for name, P, F in parts:
        lines.append(f"usemtl {name}")
        lines += ["f " + " ".join(str(k + off + 1) for k in f) for f in F]
        off += len(P)
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def mask(tmp_path_factory):
    d = tmp_path_factory.mktemp("mask")
    mask_obj(d / "mask.obj")
    (d / "mask.toml").write_text(SCENE)
    return d / "mask.toml"


def test_material_albedo_is_the_shaders_palette():
    """The export's eye and teeth colours are the fragment shader's, number for number."""
    src = (ROOT / "src/skinwrinkles/render/shaders/skin.frag.glsl").read_text()
    body = src[src.index("vec3 albedo_of("):]
    body = body[:body.index("\n}")]
    got = {int(k): tuple(float(x) for x in v.split(","))
           for k, v in re.findall(r"if \(k == (\d+)\) return vec3\(([^)]*)\)", body)}
    assert len(MATERIAL_ALBEDO) == len(MATERIAL_KINDS) and MATERIAL_ALBEDO[0] is None
    assert got == {k: tuple(c) for k, c in enumerate(MATERIAL_ALBEDO) if c is not None}


def test_carried_material_by_kind():
    rgb = SkinColor(melanin=0.4).rgb()
    code = np.round(rgb * 255) / 255                  # as the base-colour PNG holds it
    skin, mode = carried_material("material:M_BackHead", rgb)
    assert mode == "OPAQUE" and skin[3] == 1.0
    np.testing.assert_allclose(skin[:3], srgb_to_linear(code), atol=1e-6)
    assert carried_material("unwrinkled", rgb) == (skin, mode)     # no telling name: skin
    sclera, _ = carried_material("M_ScleraRight", rgb)
    np.testing.assert_allclose(sclera[:3], srgb_to_linear(np.round(np.array(
        MATERIAL_ALBEDO[1]) * 255) / 255), atol=1e-6)
    teeth, gums = carried_material("M_Teeth", rgb)[0], carried_material("M_GumsTongue", rgb)[0]
    assert teeth[0] > gums[0] and teeth[1] > 3 * gums[1]          # white teeth, red gums
    for veil in ("M_EyeOcclusion", "M_LacrimalFluid", "M_EyeBlend", "M_EyeLashes"):
        assert carried_material(veil, rgb) == ([1.0, 1.0, 1.0, 0.0], "MASK")
    # the transfer function: continuous at its knee, the end points fixed
    k = 0.04045
    assert abs(srgb_to_linear(k) - srgb_to_linear(k + 1e-9)) < 1e-8
    np.testing.assert_allclose(srgb_to_linear([0.0, 1.0]), [0.0, 1.0])


def test_gltf_and_obj_colour_the_carried_parts(mask, tmp_path):
    pygltflib = pytest.importorskip("pygltflib")
    from skinwrinkles.cli import main
    from skinwrinkles.scene import load_scene
    rgb = load_scene(mask).skin.rgb()
    assert main(["export", str(mask), "--out", str(tmp_path / "g"), "--size", "16",
                 "--quiet"]) == 0
    g = pygltflib.GLTF2().load(str(tmp_path / "g" / "wrinkled.glb"))
    mats = {m.name: m for m in g.materials}
    # the front of the sclera is its eye's iris (as the renderer paints it)
    assert set(mats) == {"M_Face", "M_BackHead", "M_ScleraLeft", "M_IrisLeft", "M_EyeOcclusion"}
    counts = {g.materials[p.material].name: g.accessors[p.indices].count // 3
              for p in g.meshes[0].primitives}
    assert 0 < counts["M_IrisLeft"] < counts["M_ScleraLeft"]
    assert counts["M_IrisLeft"] + counts["M_ScleraLeft"] == 320
    face = mats["M_Face"]
    assert face.pbrMetallicRoughness.baseColorTexture is not None
    for name in ("M_BackHead", "M_ScleraLeft", "M_IrisLeft", "M_EyeOcclusion"):
        m = mats[name]
        factor, mode = carried_material(name, rgb)
        assert m.pbrMetallicRoughness.baseColorFactor == factor, name
        assert (m.alphaMode or "OPAQUE") == mode and m.normalTexture is None
    # the back of the head is the very colour the face's texture holds (as an importer
    # decodes it), not the grey it was
    from PIL import Image
    import io
    img = g.images[g.textures[face.pbrMetallicRoughness.baseColorTexture.index].source]
    view = g.bufferViews[img.bufferView]
    png = g.binary_blob()[view.byteOffset or 0:][:view.byteLength]
    texel = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))[0, 0] / 255.0
    np.testing.assert_allclose(mats["M_BackHead"].pbrMetallicRoughness.baseColorFactor[:3],
                               srgb_to_linear(texel), atol=1e-6)
    # OBJ: the MTL says the same (Kd; d 0 hides the shell)
    assert main(["export", str(mask), "--out", str(tmp_path / "o"), "--size", "16",
                 "--format", "obj", "--quiet"]) == 0
    mtl = (tmp_path / "o" / "wrinkled.mtl").read_text()
    blocks = {b.split("\n", 1)[0].strip(): b for b in mtl.split("newmtl ")[1:]}
    kd = [float(x) for x in re.search(r"Kd (\S+) (\S+) (\S+)", blocks["M_BackHead"]).groups()]
    np.testing.assert_allclose(kd, carried_material("M_BackHead", rgb)[0][:3], atol=1e-6)
    assert "\nd 0\n" in blocks["M_EyeOcclusion"] and "\nd 0" not in blocks["M_ScleraLeft"]


needs_validator = pytest.mark.skipif(
    not (Path(sys.prefix) / "node" / "node_modules" / "gltf-validator").is_dir(),
    reason="needs node and the npm package gltf-validator (tools/setup.sh test)")


@needs_validator
def test_the_coloured_export_passes_the_khronos_validator(mask, tmp_path):
    from skinwrinkles.cli import main
    from test_gltf_validator import _validate
    assert main(["export", str(mask), "--out", str(tmp_path / "g"), "--size", "16",
                 "--quiet"]) == 0
    (rep,) = _validate(tmp_path / "g" / "wrinkled.glb")
    assert (rep["errors"], rep["warnings"], rep["hints"]) == (0, 0, 0), rep["messages"]
    # the carried parts keep the file's UVs for their own textures: "may be unused" notes only
    assert all(re.match(r"UNUSED_OBJECT /meshes/0/primitives/[1-9]\d*/attributes/TEXCOORD_0:", m)
               for m in rep["messages"]), rep["messages"]


def test_a_reexport_keeps_the_files_own_materials(tmp_path):
    """An input glTF's carried parts keep their materials as the file has them (its own
    colours), not the export's."""
    pygltflib = pytest.importorskip("pygltflib")
    from test_reexport import _artist_glb, _export
    glb, _ = _artist_glb(tmp_path, meshopt=False)
    g = pygltflib.GLTF2().load(str(glb))
    g.materials[1].pbrMetallicRoughness = pygltflib.PbrMetallicRoughness(
        baseColorFactor=[0.1, 0.2, 0.9, 1.0])           # the artist's blue eyes
    g.save(str(glb))
    path, rep = _export(tmp_path, glb)
    assert "reexport" in rep.info
    out = pygltflib.GLTF2().load(str(path))
    eye, teeth = out.materials[1], out.materials[2]
    assert (eye.name, teeth.name) == ("Eye", "Teeth")
    assert eye.pbrMetallicRoughness.baseColorFactor == [0.1, 0.2, 0.9, 1.0]
    assert teeth.pbrMetallicRoughness is None or \
        teeth.pbrMetallicRoughness.baseColorFactor in (None, [1.0, 1.0, 1.0, 1.0])
    assert (teeth.alphaMode or "OPAQUE") == "OPAQUE"


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="needs bpy")
def test_blender_shows_the_back_of_the_head_in_skin_colour(tmp_path):
    """The bundled face's static export in Blender (Cycles): from behind, the back of the
    head is skin-coloured like the face (it rendered white: a plain material)."""
    from PIL import Image

    from skinwrinkles.cli import main
    out = tmp_path / "e"
    assert main(["export", "face", "--out", str(out), "--size", "64", "--frames", "1",
                 "--quiet"]) == 0
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "blender_check.py"),
                          str(out / "wrinkled.glb"), "--normal", str(out / "normal.png"),
                          "--render-dir", str(tmp_path / "r"), "--resolution", "96",
                          "--view=0,-1,0", "--view=0,1,0"],
                         capture_output=True, text=True, timeout=600, env=env)
    assert run.returncode == 0, run.stderr[-2000:]
    (res,) = json.loads(run.stdout.strip().splitlines()[-1]).values()
    mats = res["materials"]
    assert mats["M_Face"]["base_color"] == "texture"
    back = mats["M_BackHead"]["base_color"]
    assert back[0] > back[1] > back[2] and back[0] - back[2] > 0.15      # skin, not grey
    assert mats["M_EyeOcclusion"]["alpha"] in (0.0, "linked")
    front, behind = (np.asarray(Image.open(p).convert("RGB")).astype(float)
                     for p in res["renders"])

    def lit(img):
        return img[img.mean(-1) > 40]
    for img in (front, behind):
        px = lit(img)
        assert len(px) > 0.1 * img.shape[0] * img.shape[1]
        r, g, b = np.median(px, axis=0)
        assert r > g + 8 and g > b, (r, g, b)          # warm skin, not white or grey
    # the two sides are the same colour (no hard edge at the material border)
    hue = lambda px: np.median(px[:, 0] - px[:, 2]) / np.median(px.mean(-1))  # noqa
    assert abs(hue(lit(front)) - hue(lit(behind))) < 0.15


@pytest.mark.slow
@needs_validator
def test_the_faces_static_export_passes_the_khronos_validator(tmp_path):
    """The bundled face, its 11 carried materials coloured (4 of them masked out)."""
    import pygltflib
    from skinwrinkles.cli import main
    from test_gltf_validator import _validate
    assert main(["export", "face", "--out", str(tmp_path / "e"), "--size", "32",
                 "--frames", "1", "--quiet"]) == 0
    g = pygltflib.GLTF2().load(str(tmp_path / "e" / "wrinkled.glb"))
    modes = {m.name: m.alphaMode or "OPAQUE" for m in g.materials}
    assert {n for n, a in modes.items() if a == "MASK"} == {
        "M_EyeBlend", "M_EyeLashes", "M_EyeOcclusion", "M_LacrimalFluid"}
    (rep,) = _validate(tmp_path / "e" / "wrinkled.glb")
    assert (rep["errors"], rep["warnings"], rep["hints"]) == (0, 0, 0), rep["messages"]
    assert all(re.match(r"UNUSED_OBJECT /meshes/0/primitives/[1-9]\d*/attributes/TEXCOORD_0:", m)
               for m in rep["messages"]), rep["messages"]
