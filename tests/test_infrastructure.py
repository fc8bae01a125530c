"""Errors, parameters, atomic outputs, mesh files and the command line."""

import json
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from conftest import grid, read_glb
from skinwrinkles.core.errors import MeshError, SceneError
from skinwrinkles.mesh.mesh import validate_mesh
from skinwrinkles.io.meshes import load_mesh, save_mesh
from skinwrinkles.io.output import OutputDir, save_json, save_png16
from skinwrinkles.core.params import from_mapping, param, to_mapping


@dataclass
class _P:
    size: int = param(512, lo=16, hi=16384, doc="texels")
    ratio: float = param(0.5, lo=0.0, hi=1.0)
    mode: str = param("flat", choices=("flat", "smooth"))
    pair: list[float] = param([1.0, 0.0])


def test_params_defaults_and_roundtrip():
    p = from_mapping(_P, {"size": 64, "ratio": 1})
    assert p.size == 64 and p.ratio == 1.0 and p.mode == "flat"
    assert from_mapping(_P, to_mapping(p)) == p


@pytest.mark.parametrize("table, place", [
    ({"sise": 3}, "fine.sise"),
    ({"size": 8}, "fine.size"),
    ({"size": "big"}, "fine.size"),
    ({"ratio": 1.5}, "fine.ratio"),
    ({"ratio": True}, "fine.ratio"),
    ({"mode": "wavy"}, "fine.mode"),
    ({"pair": [1.0, "x"]}, "fine.pair[1]"),
])
def test_params_reject_with_the_key(table, place):
    with pytest.raises(SceneError) as e:
        from_mapping(_P, table, where="fine", file="s.toml")
    assert e.value.place == place
    assert e.value.line().startswith("s.toml: " + place)
    assert "fix:" in e.value.line()


def test_unknown_key_suggests_the_close_one():
    with pytest.raises(SceneError, match="did you mean 'size'"):
        from_mapping(_P, {"sizes": 3})


def _read_png(path):
    """Decode a PNG with pypng, an implementation independent of ours: the pixels as an
    (h, w, planes) array of the file's own bit depth, and pypng's info dict."""
    import png
    w, h, rows, info = png.Reader(filename=str(path)).read()
    dtype = np.uint16 if info["bitdepth"] == 16 else np.uint8
    pixels = np.vstack([np.asarray(r, dtype) for r in rows]).reshape(h, w, info["planes"])
    return pixels, info


def test_png16_rgb_and_grey_roundtrip(tmp_path):
    rgb = np.random.default_rng(0).random((5, 7, 3))
    save_png16(tmp_path / "n.png", rgb)
    back, info = _read_png(tmp_path / "n.png")
    assert (info["bitdepth"], info["planes"], info["greyscale"], info["alpha"]) == (16, 3, False, False)
    assert info["size"] == (7, 5) and back.shape == (5, 7, 3)
    assert np.array_equal(back, np.round(rgb * 65535).astype(np.uint16))
    grey = np.linspace(0, 1, 12).reshape(3, 4)
    save_png16(tmp_path / "g.png", grey)
    back, info = _read_png(tmp_path / "g.png")
    assert (info["bitdepth"], info["planes"], info["greyscale"], info["alpha"]) == (16, 1, True, False)
    assert info["size"] == (4, 3)
    assert np.array_equal(back[..., 0], np.round(grey * 65535).astype(np.uint16))
    import imageio.v3 as iio
    assert np.array_equal(iio.imread(tmp_path / "g.png"), np.round(grey * 65535).astype(np.uint16))


def test_png16_values_are_exact_and_big_endian(tmp_path):
    """Known values, written out by hand: a byte-order or scale bug cannot match them."""
    img = np.array([[0.0, 1 / 65535, 256 / 65535, 0.5],
                    [1.0, 1.5, -0.25, 65534 / 65535]])         # out-of-range values are clipped
    save_png16(tmp_path / "v.png", img)
    back, info = _read_png(tmp_path / "v.png")
    assert info["bitdepth"] == 16 and back.shape == (2, 4, 1)
    assert back[..., 0].tolist() == [[0, 1, 256, 32768], [65535, 65535, 0, 65534]]
    rgb = np.zeros((1, 2, 3))
    rgb[0, 0] = [1.0, 0.0, 0.0]                                # red, then blue: channel order
    rgb[0, 1] = [0.0, 0.0, 1.0]
    save_png16(tmp_path / "c.png", rgb)
    back, _ = _read_png(tmp_path / "c.png")
    assert back.tolist() == [[[65535, 0, 0], [0, 0, 65535]]]


def test_png8_is_eight_bit_with_exact_values(tmp_path):
    from skinwrinkles.io.output import save_png8
    img = np.array([[[0.0, 0.5, 1.0], [1 / 255, 254 / 255, 2.0]]])
    save_png8(tmp_path / "e.png", img)
    back, info = _read_png(tmp_path / "e.png")
    assert (info["bitdepth"], info["planes"], info["size"]) == (8, 3, (2, 1))
    assert back.tolist() == [[[0, 128, 255], [1, 254, 255]]]


def test_output_dir_commits_only_on_success(tmp_path):
    root = tmp_path / "out"
    with OutputDir(root, "fine") as out:
        save_json(out.path("a.json"), {"x": 1})
        save_json(out.path("b.json"), {"x": 2})
    assert sorted(p.name for p in root.iterdir() if not p.name.startswith(".")) == ["a.json", "b.json"]
    with pytest.raises(KeyboardInterrupt):
        with OutputDir(root, "fine") as out:
            save_json(out.path("a.json"), {"x": 99})
            raise KeyboardInterrupt
    assert json.loads((root / "a.json").read_text()) == {"x": 1}
    assert not any(p.name.startswith(".staging") for p in root.iterdir())
    # a rerun that writes fewer files removes the stale ones of the same command
    with OutputDir(root, "fine") as out:
        save_json(out.path("a.json"), {"x": 3})
    assert out.removed == ["b.json"] and not (root / "b.json").exists()


def test_mesh_roundtrip_formats(tmp_path):
    V, F = grid(3)
    UV = V[:, :2] / 10.0
    for ext in (".obj", ".ply", ".glb"):
        p = save_mesh(tmp_path / f"m{ext}", V, F, UV=UV if ext != ".ply" else None, unit="cm")
        m = load_mesh(p, unit="cm")
        assert m.F.shape == F.shape
        np.testing.assert_allclose(np.sort(m.V, axis=0), np.sort(V, axis=0), atol=1e-5)
    m = load_mesh(tmp_path / "m.obj", unit="cm")
    assert m.UV is not None


def test_glb_mesh_file_follows_gltf_conventions(tmp_path):
    """save_mesh's .glb read with pygltflib: the unit asked for, v = 1 - v ours, the triangles
    as given; load_mesh brings back our own (mm, v up)."""
    V, F = grid(3)
    UV = np.c_[V[:, 0] / 10.0, V[:, 1] / 40.0 + 0.1]                   # v not symmetric about 1/2
    p = save_mesh(tmp_path / "m.glb", V, F, UV=UV, unit="cm")
    _, _, r = read_glb(p)
    np.testing.assert_allclose(r["V"], V / 10.0, rtol=1e-6, atol=1e-6)   # cm
    np.testing.assert_allclose(r["UV"], np.c_[UV[:, 0], 1.0 - UV[:, 1]], atol=1e-6)
    assert r["F"].tolist() == F.tolist()
    m = load_mesh(p, unit="cm")
    np.testing.assert_allclose(m.V, V, atol=1e-5)
    np.testing.assert_allclose(m.UV, UV, atol=1e-6)


def test_quads_are_triangulated(tmp_path):
    p = tmp_path / "q.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    m = load_mesh(p, unit="dm")
    assert m.F.shape == (2, 3) and m.V.max() == pytest.approx(100.0)


@pytest.mark.parametrize("text, needle", [
    ("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n", "NaN"),
    ("v 0 0 0\nv 1 0 0\nv inf 1 0\nf 1 2 3\n", "NaN or infinite"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "2 corner"),
    ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "zero area"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -5\n", "out of range"),
    ("", "empty"),
])
def test_bad_obj_is_one_clear_error(tmp_path, text, needle):
    p = tmp_path / "bad.obj"
    p.write_text(text)
    with pytest.raises(MeshError) as e:
        load_mesh(p)
    assert needle in e.value.line() and str(p) in e.value.line()


def test_binary_obj_and_missing_file(tmp_path):
    p = tmp_path / "bin.obj"
    p.write_bytes(b"\x00\x01\x02binary" * 10)
    with pytest.raises(MeshError, match="binary"):
        load_mesh(p)
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "nothere.obj")


def test_non_manifold_is_reported_not_fixed():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    warnings = validate_mesh(V, F)
    assert any("non-manifold" in w for w in warnings)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "skinwrinkles", *args], capture_output=True,
                          text=True, cwd=cwd)


def test_cli_help_and_unknown_command():
    assert _cli("--help").returncode == 0
    r = _cli("frobnicate")
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_outputs_get_the_usual_file_mode(tmp_path):
    import os
    import stat
    p = save_json(tmp_path / "m.json", {})
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask


def test_public_api_names_resolve_to_functions_even_after_submodule_imports():
    import skinwrinkles
    import skinwrinkles.dynamics.frame  # noqa: F401  (imports the shrinkage and modulation modules)
    for name in skinwrinkles.__all__:
        assert getattr(skinwrinkles, name) is not None
    for name in ("shrinkage", "modulation", "skin_color"):
        assert callable(getattr(skinwrinkles, name)), name


def test_quickstart_example_runs(tmp_path):
    import pathlib
    script = pathlib.Path(__file__).parent.parent / "examples" / "quickstart.py"
    r = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "height.png").stat().st_size > 0
    assert "shrinkage when shrunk by 20%: 0.200" in r.stdout
