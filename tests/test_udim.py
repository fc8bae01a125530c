"""One image per UDIM tile with mapping.method = "uv" over several tiles (issue 12 part 3)."""

import json
from pathlib import Path

import numpy as np
import pytest

from skinwrinkles.core.errors import MappingError
from skinwrinkles.fields.direction_field import DirectionFieldError
from skinwrinkles.texture.space import MappingOptions, map_mesh
from skinwrinkles.texture.uv import UdimLayout, file_uv, tile_blocks, tile_file_name
from test_loaders import _grid_obj

ICT = Path("/work/shared/data/ict-facekit/generic_neutral_mesh.obj.gz")

SCENE = '''[scene]
name = "udim"
[part]
mesh = "q.obj"
unit = "cm"
[mapping]
method = "uv"
[fine]
size = 32
[[field]]
name = "a"
direction = [0.0, 1.0, 0.0]
magnitude = 0.6
[[field]]
name = "b"
[[field.vectors]]
near_uv = [0.2, 0.5]
angle = 0.0
magnitude = 0.4
[[field.vectors]]
near_uv = [2.8, 0.5]
angle = 90.0
magnitude = 0.4
'''


def _scene_file(tmp_path, text=SCENE):
    obj, _ = _grid_obj(8)                     # Left in tile 1001, Right in tile 1003
    (tmp_path / "q.obj").write_text(obj)
    (tmp_path / "s.toml").write_text(text)
    return tmp_path / "s.toml"


def _png(path):
    import png
    w, h, rows, info = png.Reader(filename=str(path)).read()
    a = np.array(list(rows))
    return a.reshape(h, w, -1) if info["planes"] > 1 else a


def test_layout_round_trip_and_texel_centres():
    lay = UdimLayout.of([1011, 1002, 1001, 1002])
    assert lay.tiles == (1001, 1002, 1011) and lay.grid == 2 and lay.several
    rng = np.random.default_rng(0)
    tiles = rng.choice(lay.tiles, 200)
    uv = rng.random((200, 2)) + np.array([UdimLayout.offset(t) for t in tiles])
    inner = lay.to_internal(uv)
    assert inner.min() >= 0 and inner.max() <= 1
    np.testing.assert_allclose(lay.to_file(inner), uv, atol=1e-12)
    np.testing.assert_allclose(lay.to_file(inner, tiles), uv, atol=1e-12)
    # texel centre (i, j) of tile t's N x N block is UV (t_u + (i + .5) / N, t_v + 1 - (j + .5) / N)
    n = 8
    for t in lay.tiles:
        r0, r1, c0, c1 = lay.block(t, n)
        i, j = np.meshgrid(np.arange(n), np.arange(n))
        centre = np.c_[(c0 + i.ravel() + 0.5) / (lay.grid * n),
                       1.0 - (r0 + j.ravel() + 0.5) / (lay.grid * n)]
        want = UdimLayout.offset(t) + np.c_[(i.ravel() + 0.5) / n, 1 - (j.ravel() + 0.5) / n]
        np.testing.assert_allclose(lay.to_file(centre), want, atol=1e-12)
    assert tile_file_name("height_2.png", 1011) == "height_2.1011.png"
    with pytest.raises(ValueError, match="tile 1005"):
        lay.to_internal(np.array([[4.5, 0.5]]))


def test_two_tiles_map_unchanged_and_side_by_side(tmp_path):
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session.runtime import Session
    s = Session(load_scene(_scene_file(tmp_path)))
    ts, body = s.texture_space, s.body
    assert ts.udim.tiles == (1001, 1003) and ts.report["udim_tiles"] == [1001, 1003]
    assert ts.report["one_to_one"] and ts.uv.min() >= 0 and ts.uv.max() <= 1
    np.testing.assert_allclose(file_uv(ts, ts.uv, body.F), body.UV, atol=1e-12)
    # one tile of the same file keeps today's texture space: the UVs less the tile offset
    left = body.UV[:, 0] < 1
    Fl = body.F[left[body.F].all(axis=1)]
    ts1 = map_mesh(body.V, Fl, MappingOptions(method="uv"), uv=body.UV)
    assert not ts1.udim.several and ts1.report["udim_tile"] == 1001
    np.testing.assert_array_equal(ts1.uv[np.unique(Fl)], body.UV[np.unique(Fl)])
    # a triangle across a tile border is refused in one line
    bad = body.UV.copy()
    bad[np.unique(body.F[~left[body.F].all(axis=1)])] -= [1.7, 0.0]   # Right into u ~ 0.8..1.3
    with pytest.raises(MappingError) as e:
        map_mesh(body.V, body.F, MappingOptions(method="uv"), uv=bad)
    assert "UDIM tile border" in e.value.line() and "\n" not in e.value.line()


def test_near_uv_of_any_tile_and_a_wrong_tile(tmp_path):
    from skinwrinkles.fields.direction_field import resolve_vectors
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session.runtime import Session
    s = Session(load_scene(_scene_file(tmp_path)))
    ids, _ = resolve_vectors(s.scene.field[1], s.body.V, s.texture_space, s.body.F)
    np.testing.assert_allclose(s.body.UV[ids], [[0.25, 0.5], [2.75, 0.5]], atol=0.07)
    assert s.body.UV[ids[1], 0] > 2                           # the vertex in tile 1003
    bad = _scene_file(tmp_path, SCENE.replace("near_uv = [2.8, 0.5]", "near_uv = [1.5, 0.5]"))
    with pytest.raises(DirectionFieldError) as e:
        Session(load_scene(bad)).fields
    line = e.value.line()
    assert "tile 1002" in line and "1001, 1003" in line and "near_uv" in line


def test_fine_writes_one_image_per_tile(tmp_path, capsys):
    from skinwrinkles.cli import main
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session.runtime import Session
    scene = _scene_file(tmp_path)
    assert main(["fine", str(scene), "--out", str(tmp_path / "f"), "--quiet"]) == 0
    names = sorted(p.name for p in (tmp_path / "f").iterdir())
    for stem in ("height", "height_1", "height_2", "normal", "preview_height", "preview_normal"):
        for t in (1001, 1003):
            assert f"{stem}.{t}.png" in names
    assert "height.png" not in names
    rec = json.loads((tmp_path / "f" / "fine.json").read_text())
    assert rec["udim_tiles"] == [1001, 1003] and rec["tile_size"] == 32 and rec["size"] == 64
    a, b = _png(tmp_path / "f" / "height.1001.png"), _png(tmp_path / "f" / "height.1003.png")
    assert a.shape == b.shape == (32, 32)
    # Left covers u in [0, 0.5] of tile 1001, Right u in [0.5, 1] of tile 1003
    assert (a[:, :15] < 65535).any() and (a[:, 17:] == 65535).all()
    assert (b[:, 17:] < 65535).any() and (b[:, :15] == 65535).all()
    # the tiles are the blocks of the session's packed maps
    s = Session(load_scene(scene))
    h = s.heights()
    (t1, (h1, _)), (t3, (h3, _)) = tile_blocks(s.texture_space, h)
    assert (t1, t3) == (1001, 1003) and h1.shape == (32, 32)
    assert np.abs(a / 65535.0 - np.clip(_sum(h, 1001, s), 0, 1)).max() < 2e-5


def _sum(h, tile, s):
    from skinwrinkles.wrinkles.furrows import superimpose
    blocks = dict(tile_blocks(s.texture_space, h))[tile]
    out = blocks[0]
    for other in blocks[1:]:
        out = superimpose(out, other, s.scene.fine.combine)
    return out


@pytest.mark.parametrize("fmt", ["gltf", "obj"])
def test_export_keeps_the_file_uvs_with_a_material_per_tile(tmp_path, fmt):
    from skinwrinkles.cli import main
    from skinwrinkles.io.meshes import load_mesh
    scene = _scene_file(tmp_path)
    out = tmp_path / "e"
    assert main(["export", str(scene), "--out", str(out), "--format", fmt, "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    for t in (1001, 1003):
        assert {f"normal.{t}.png", f"base_color.{t}.png", f"height.{t}.png"} <= names
    src = load_mesh(tmp_path / "q.obj")
    file_uvs = np.unique(src.UV.round(6), axis=0)
    if fmt == "gltf":
        import pygltflib as gl
        g = gl.GLTF2().load_binary(str(out / "wrinkled.glb"))
        # the file's materials, each with its tile's maps (Left in 1001, Right in 1003)
        assert [m.name for m in g.materials] == ["Left", "Right"]
        assert len(g.images) == 4
        acc = g.accessors[g.meshes[0].primitives[0].attributes.TEXCOORD_0]
        view = g.bufferViews[acc.bufferView]
        blob = g.binary_blob()
        uv = np.frombuffer(blob[view.byteOffset + (acc.byteOffset or 0):][:acc.count * 8],
                           np.float32).reshape(-1, 2).astype(np.float64)
        uv[:, 1] = 1.0 - uv[:, 1]
        # tile 1003 stays at u in [2.5, 3]: no texture transform, the sampler repeats
        assert uv[:, 0].max() == pytest.approx(3.0) and g.samplers[0].wrapS == gl.REPEAT
    else:
        text = (out / "wrinkled.obj").read_text()
        assert "usemtl Left" in text and "usemtl Right" in text
        mtl = (out / "wrinkled.mtl").read_text()
        right = mtl[mtl.index("newmtl Right"):]
        assert "map_Bump -bm 1.0 normal.1003.png" in right and "newmtl Left" in mtl
        uv = np.array([[float(x) for x in ln.split()[1:3]] for ln in text.splitlines()
                       if ln.startswith("vt ")])
    d = np.abs(uv[:, None, :] - file_uvs[None]).max(axis=2).min(axis=1)
    assert d.max() < 1e-6                                      # every UV is one of the file's


@pytest.mark.slow
def test_render_samples_each_tile(tmp_path):
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session.rendering import render_scene
    res = render_scene(load_scene(_scene_file(tmp_path)), frames=1, size=96)
    img = res.images[0].astype(float)
    assert res.info["texture_size"] == 64 and img.std() > 1.0


@pytest.mark.slow
def test_ict_head_across_two_tiles(tmp_path):
    """M_Face (tile 1001) and M_BackHead (1002): per-tile maps, file UVs kept on export."""
    if not ICT.exists():
        pytest.skip("ICT-FaceKit data not present")
    from skinwrinkles.cli import main
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session.runtime import Session
    (tmp_path / "s.toml").write_text(f'''[scene]
name = "ict2"
[part]
mesh = "{ICT}"
unit = "cm"
select = ["material:M_Face", "material:M_BackHead"]
[mapping]
method = "uv"
[fine]
size = 128
[[field]]
name = "up"
direction = [0.0, 1.0, 0.0]
[[field]]
name = "across"
direction = [1.0, 0.0, 0.0]
magnitude = 0.3
''')
    s = Session(load_scene(tmp_path / "s.toml"))
    assert s.texture_space.udim.tiles == (1001, 1002)
    np.testing.assert_allclose(file_uv(s.texture_space, s.texture_space.uv, s.body.F),
                               s.body.UV, atol=1e-12)
    assert main(["fine", str(tmp_path / "s.toml"), "--out", str(tmp_path / "f"), "--quiet"]) == 0
    for t in (1001, 1002):
        h = _png(tmp_path / "f" / f"height.{t}.png")
        assert h.shape == (128, 128) and (h < 60000).mean() > 0.05     # carved in both tiles
    assert main(["export", str(tmp_path / "s.toml"), "--out", str(tmp_path / "e"),
                 "--quiet"]) == 0
    import pygltflib as gl
    g = gl.GLTF2().load_binary(str(tmp_path / "e" / "wrinkled.glb"))
    # the wrinkled tiles' materials, then what part.select left out, one per file material
    # (coloured as the renderer draws it: export.glb.carried_material)
    carried = sorted({m.split(":", 1)[1] for m in s.carried_mesh.materials})
    assert [m.name for m in g.materials][:2] == ["M_Face", "M_BackHead"]
    assert sorted(m.name for m in g.materials[2:]) == carried
    acc = g.accessors[g.meshes[0].primitives[0].attributes.TEXCOORD_0]
    view = g.bufferViews[acc.bufferView]
    uv = np.frombuffer(g.binary_blob()[view.byteOffset + (acc.byteOffset or 0):][:acc.count * 8],
                       np.float32).reshape(-1, 2).astype(np.float64)[:len(s.body.UV)]
    uv[:, 1] = 1.0 - uv[:, 1]
    assert np.abs(uv - s.body.UV).max() < 1e-6          # the file's UVs, both tiles'
    assert uv[:, 0].max() > 1.5


def test_viewer_click_stores_the_file_uv_of_its_tile(tmp_path):
    from skinwrinkles.scene import load_scene
    from skinwrinkles.viewer.model import ViewerModel
    model = ViewerModel(load_scene(_scene_file(tmp_path)), texture_size=16)
    try:
        j = model.add_direction_vector(1, [0.85, 0.25], [1.0, 0.0], 0.5)   # tile 1003's cell
        model.wait()
        v = model.scene.field[1].vectors[j]
        np.testing.assert_allclose(v.near_uv, [2.7, 0.5])
        np.testing.assert_allclose(model._anchor_uv(v), [0.85, 0.25], atol=0.05)
    finally:
        close = getattr(model, "close", None)
        if close is not None:
            close()


def test_tiled_gltf_is_valid(tmp_path):
    import test_gltf_validator as tv
    if not tv.MODULES.joinpath("gltf-validator").is_dir():
        pytest.skip("needs the npm package gltf-validator")
    from skinwrinkles.cli import main
    scene = _scene_file(tmp_path)
    assert main(["export", str(scene), "--out", str(tmp_path / "e"), "--quiet"]) == 0
    (rep,) = tv._validate(tmp_path / "e" / "wrinkled.glb")
    assert (rep["errors"], rep["warnings"], rep["hints"]) == (0, 0, 0), rep["messages"]


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["obj", "gltf"])
def test_blender_wires_each_tiles_normal_map(tmp_path, fmt):
    import importlib.util
    if importlib.util.find_spec("bpy") is None:
        pytest.skip("bpy is not installed")
    from skinwrinkles.cli import main
    from test_blender import _blender
    out = tmp_path / "e"
    assert main(["export", str(_scene_file(tmp_path)), "--out", str(out), "--format", fmt,
                 "--quiet"]) == 0
    mesh = out / ("wrinkled.obj" if fmt == "obj" else "wrinkled.glb")
    res = _blender([mesh], out / "normal.1003.png", tmp_path / "bl")[str(mesh)]
    mats = res["materials"]
    assert sorted(mats) == ["Left", "Right"]
    for name, t in (("Left", 1001), ("Right", 1003)):
        m = mats[name]
        assert m["normal_input"] == "NORMAL_MAP" and m["strength"] == 1.0
        assert m["image"].startswith(f"normal.{t}")
    assert mats["Right"]["image_matches"]


def test_material_over_two_tiles_is_named_per_tile():
    from types import SimpleNamespace

    from skinwrinkles.export.udim import material_groups
    F = np.arange(12).reshape(4, 3)
    mesh = SimpleNamespace(groups={"material:Skin": np.array([0, 1, 2]), "material:Lip": [3]})
    model = SimpleNamespace(body=SimpleNamespace(F=F, faces=None, mesh=mesh))
    group, mats = material_groups(model, F, np.array([1001, 1002, 1001, 1001]), "s")
    assert mats == [("Lip", 1001), ("Skin.1001", 1001), ("Skin.1002", 1002)]
    assert [mats[g][0] for g in group] == ["Skin.1001", "Skin.1002", "Skin.1001", "Lip"]
    # a refined mesh (not the file's triangles): the scene's name per tile
    group, mats = material_groups(model, F[:2], np.array([1001, 1002]), "s")
    assert mats == [("s.1001", 1001), ("s.1002", 1002)]


def test_export_tile_maps_are_the_fine_commands(tmp_path):
    from skinwrinkles.cli import main
    scene = _scene_file(tmp_path)
    assert main(["fine", str(scene), "--out", str(tmp_path / "f"), "--quiet"]) == 0
    assert main(["export", str(scene), "--out", str(tmp_path / "e"), "--quiet"]) == 0
    for t in (1001, 1003):
        np.testing.assert_array_equal(_png(tmp_path / "f" / f"normal.{t}.png"),
                                      _png(tmp_path / "e" / f"normal16.{t}.png"))
        np.testing.assert_array_equal(_png(tmp_path / "f" / f"height.{t}.png"),
                                      _png(tmp_path / "e" / f"height.{t}.png"))


def test_large_writes_the_file_uvs(tmp_path):
    from skinwrinkles.cli import main
    from skinwrinkles.io.meshes import load_mesh
    scene = _scene_file(tmp_path)
    assert main(["large", str(scene), "--out", str(tmp_path / "l")]) == 0
    src = np.unique(load_mesh(tmp_path / "q.obj").UV.round(6), axis=0)
    for name in ("refined.obj", "wrinkled.obj"):
        uv = np.array([[float(x) for x in ln.split()[1:3]] for ln in
                       (tmp_path / "l" / name).read_text().splitlines() if ln.startswith("vt ")])
        d = np.abs(uv[:, None, :] - src[None]).max(axis=2).min(axis=1)
        assert d.max() < 1e-6 and uv[:, 0].max() == 3.0      # tile 1003's own u, unchanged


def test_animate_writes_height_frames_per_tile(tmp_path):
    from skinwrinkles.cli import main
    scene = _scene_file(tmp_path)
    assert main(["animate", str(scene), "--out", str(tmp_path / "a"), "--frames", "2",
                 "--quiet"]) == 0
    names = {p.name for p in (tmp_path / "a").iterdir()}
    assert {"height_0000.1001.png", "height_0001.1003.png"} <= names
    assert not any(n.startswith("height_0000.png") for n in names)
    vt = [ln for ln in (tmp_path / "a" / "frame_0000.obj").read_text().splitlines()
          if ln.startswith("vt ")]
    assert max(float(ln.split()[1]) for ln in vt) == 3.0       # the file's UVs
