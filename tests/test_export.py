"""export: glTF 2.0 / OBJ with the maps, loaded back by trimesh."""

import json

import numpy as np
import pytest

from skinwrinkles.export.exporter import bake_maps, unweld_seam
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


def _load_glb(path):
    import trimesh
    s = trimesh.load(str(path))
    geoms = list(s.geometry.values()) if hasattr(s, "geometry") else [s]
    assert len(geoms) == 1
    return geoms[0]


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
    m = _load_glb(tmp_path / "wrinkled.glb")
    assert len(m.vertices) == info["vertices_written"] == info["vertices"]
    assert info["vertices"] > 1391                        # refined around the wrinkles
    mat = m.visual.material
    assert mat.baseColorTexture is not None and mat.normalTexture is not None
    assert mat.baseColorTexture.size == (64, 64)
    # metres, and the forehead's size (about 14 cm across)
    ext = m.vertices.max(0) - m.vertices.min(0)
    assert 0.10 < ext[0] < 0.2
    # the texture coordinates come back as written (v up)
    from skinwrinkles.scene import load_scene
    from skinwrinkles.viewer.model import ViewerModel
    vm = ViewerModel(load_scene("forehead"), texture_size=64, background=False)
    np.testing.assert_allclose(m.visual.uv, vm.UV, atol=1e-6)
    from PIL import Image
    h = np.asarray(Image.open(tmp_path / "height.png"))
    assert h.dtype == np.uint16 or Image.open(tmp_path / "height.png").mode.startswith("I")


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
    assert getattr(m.visual.material, "image", None) is not None   # map_Kd was found
    assert 100 < np.ptp(m.vertices[:, 0]) < 200                    # millimetres


@pytest.mark.slow
def test_animated_finger_exports_one_file_per_frame(tmp_path):
    from skinwrinkles.cli import main
    scene = tmp_path / "finger.toml"
    scene.write_text(FINGER_SCENE)
    out = tmp_path / "out"
    assert main(["export", str(scene), "--out", str(out), "--quiet"]) == 0
    info = json.loads((out / "export.json").read_text())
    assert info["animated"] and info["frames"] == 3
    meshes = [_load_glb(out / f"frame_{i:04d}.glb") for i in range(3)]
    assert all(len(m.vertices) == info["vertices_written"] for m in meshes)
    assert info["seam_duplicates"] > 0                        # cylindrical u
    assert np.abs(meshes[1].vertices - meshes[0].vertices).max() > 1e-3   # it moved (metres)
    from PIL import Image
    nrm = np.asarray(Image.open(out / "normal.png")).astype(float) / 255
    assert nrm[..., 0].std() > 0.005                          # fine furrows in the normal map
    # each frame carries its own fine wrinkles, modulated by that frame's shrinkage
    assert info["per_frame_maps"]
    tex = [np.asarray(m.visual.material.normalTexture).astype(float) for m in meshes]
    assert np.abs(tex[1] - tex[0]).max() > 2                  # the fist changes the wrinkles
    h0 = np.asarray(Image.open(out / "frame_0000_height.png")).astype(float)
    h2 = np.asarray(Image.open(out / "frame_0002_height.png")).astype(float)
    np.testing.assert_allclose(h0, h2)                        # back at rest: same as frame 0


def test_bad_format_and_frames_are_usage_errors(tmp_path):
    from skinwrinkles.cli import main
    assert main(["export", "forehead", "--out", str(tmp_path), "--frames", "0"]) == 2
    with pytest.raises(SystemExit):
        main(["export", "forehead", "--out", str(tmp_path), "--format", "fbx"])
