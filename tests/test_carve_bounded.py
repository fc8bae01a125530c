"""Carving in bounded memory (issue 17, part 1): the same bytes whatever the threads,
processes and strips, and the pieces that make it (row counts for the start points,
strips of the normal map, streamed PNGs, the fast deflater of big maps)."""

import math

import numpy as np
import png
import pytest

from conftest import uv_cylinder as cylinder
from conftest import uv_grid as grid
from skinwrinkles.io import output
from skinwrinkles.io.output import png_bytes, save_png16, save_png_rows, to_uint8, to_uint16
from skinwrinkles.texture.raster import triangle_index_image
from skinwrinkles.wrinkles import furrows
from skinwrinkles.wrinkles.furrows import (FurrowParams, carve_all, combined_rows, normal_map,
                                           normal_map_rows, superimpose)

P = FurrowParams(size=128, reference_size=128)


def uniform(uv, angle, m):
    return np.tile([m * math.cos(angle), m * math.sin(angle)], (len(uv), 1))


def _same(a, b):
    for x, y in zip(a, b, strict=True):
        assert x.height.dtype == np.float32
        assert x.height.tobytes() == y.height.tobytes()
        assert x.occupancy.tobytes() == y.occupancy.tobytes()
        assert x.furrow_id.tobytes() == y.furrow_id.tobytes()
        assert x.segments.tobytes() == y.segments.tobytes()
        assert x.starts.tobytes() == y.starts.tobytes()
        assert np.array_equal(x.mask, y.mask)


@pytest.mark.parametrize("wrap", [False, True])
def test_one_thread_two_threads_and_processes_give_the_same_arrays(wrap):
    uv, F = cylinder(8, 3) if wrap else grid(4)
    fields = [uniform(uv, 0.3, 0.5), uniform(uv, 1.6, 0.4), uniform(uv, 2.4, 0.8)]
    one = carve_all(uv, F, fields, 128, seed=9, params=P, workers=1, wrap_u=wrap)
    two = carve_all(uv, F, fields, 128, seed=9, params=P, workers=2, wrap_u=wrap)
    procs = carve_all(uv, F, fields, 128, seed=9, params=P, workers=2, pool="processes",
                      wrap_u=wrap)
    _same(one, two)
    _same(one, procs)
    assert two[0].mask is two[1].mask                 # one mask for the fields, not one each
    other = carve_all(uv, F, fields, 128, seed=10, params=P, workers=2, wrap_u=wrap)
    assert other[0].height.tobytes() != one[0].height.tobytes()   # (the test can fail)


def test_processes_report_progress_and_a_bad_pool_is_refused():
    uv, F = grid(3)
    seen = []
    carve_all(uv, F, [uniform(uv, 0.3, 0.5)] * 2, 64, params=P, workers=2, pool="processes",
              progress=seen.append)
    assert seen[-1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="pool"):
        carve_all(uv, F, [uniform(uv, 0.3, 0.5)], 64, pool="fibres")


def test_kth_mapped_texel_is_the_kth_of_the_row_major_list():
    uv, F = grid(5)
    tri = triangle_index_image(uv * 0.6 + 0.2, F, 97)           # rows with and without texels
    mask = tri >= 0
    rowcum = np.zeros(98, np.int64)
    np.cumsum(np.count_nonzero(mask, axis=1), out=rowcum[1:])
    flat = np.flatnonzero(mask)
    for k in [0, 1, len(flat) // 3, len(flat) // 2, len(flat) - 1]:
        i, j = furrows._kth_mapped(tri, rowcum, k)
        assert i * 97 + j == flat[k]


@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize("combine", ["sum", "min"])
def test_normal_map_strips_are_the_whole_maps_bits(wrap, combine):
    rng = np.random.default_rng(4)
    H, W = 37, 23
    h = [1 - 0.6 * rng.random((H, W)), 1 - 0.6 * rng.random((H, W))]
    whole = normal_map(superimpose(h[0], h[1], combine), 3.7, wrap)
    for step in (1, 2, 5, H):
        rows = [(r, min(r + step, H)) for r in range(0, H, step)]
        strips = np.concatenate([normal_map_rows(h, combine, a, b, 3.7, wrap) for a, b in rows])
        assert strips.tobytes() == whole.tobytes()
        comb = np.concatenate([combined_rows(h, combine, a, b) for a, b in rows])
        assert comb.tobytes() == superimpose(h[0], h[1], combine).tobytes()
    bumpy = normal_map(superimpose(h[0], h[1], combine), 1.0, wrap)
    assert bumpy.tobytes() != whole.tobytes()


def test_quantizing_strips_rounds_as_numpy():
    rng = np.random.default_rng(2)
    a = np.concatenate([rng.random(20_000) * 1.2 - 0.1, (np.arange(65535) + 0.5) / 65535,
                        (np.arange(255) + 0.5) / 255, [0.0, 1.0, -0.0]])
    for dtype in (np.float64, np.float32):
        x = a.astype(dtype)[:, None, None]                 # (k, 1, 1): one sample a row
        lines, finite = output._scanlines(x, 16)
        assert finite and (lines[:, 0] == 0).all()         # each scanline's filter byte
        assert np.array_equal(lines[:, 1:].copy().view(">u2")[:, 0],
                              to_uint16(x.astype(np.float64)).ravel())
        lines, _ = output._scanlines(x, 8)
        assert np.array_equal(lines[:, 1], to_uint8(x.astype(np.float64)).ravel())
    assert not output._scanlines(np.array([[[np.nan]]]), 16)[1]


def test_a_map_and_its_preview_from_one_pass_are_each_alone(tmp_path):
    rng = np.random.default_rng(4)
    img = rng.random((2100, 2050)).astype(np.float32)  # past PNG_FAST_TEXELS: ISA-L's deflate
    strips = (img[r:r + 37] for r in range(0, len(img), 37))
    output.save_png_variants([(tmp_path / "a16.png", 16), (tmp_path / "a8.png", 8)],
                             img.shape, strips)
    assert (tmp_path / "a16.png").read_bytes() == save_png16(tmp_path / "b16.png", img).read_bytes()
    assert (tmp_path / "a8.png").read_bytes() == output.save_png8(tmp_path / "b8.png",
                                                                   img).read_bytes()
    assert (tmp_path / "a8.png").read_bytes() == png_bytes(to_uint8(img))


@pytest.mark.parametrize("shape", [(7, 5), (9, 4, 3), (3, 3, 4)])
def test_png_in_strips_is_the_whole_images_bytes(tmp_path, shape, monkeypatch):
    rng = np.random.default_rng(1)
    img = rng.random(shape)
    whole = png_bytes(to_uint16(img))
    for step in (1, 2, 4, shape[0]):
        f = tmp_path / f"s{step}.png"
        save_png_rows(f, shape, (img[r:r + step] for r in range(0, shape[0], step)), 16)
        assert f.read_bytes() == whole
    monkeypatch.setattr(output, "_STRIP_BYTES", 8)                 # a row at a time
    assert save_png16(tmp_path / "w.png", img).read_bytes() == whole
    with pytest.raises(ValueError, match="rows"):
        save_png_rows(tmp_path / "x.png", shape, [img[:2]], 16)
    assert not (tmp_path / "x.png").exists()                       # nothing half written
    with pytest.raises(ValueError, match="NaN"):
        save_png_rows(tmp_path / "y.png", shape, [np.full(shape, np.nan)], 16)


def test_big_maps_use_the_fast_deflater_and_read_back_the_same(tmp_path, monkeypatch):
    rng = np.random.default_rng(3)
    img = rng.random((40, 30, 3))
    slow = save_png16(tmp_path / "slow.png", img).read_bytes()
    monkeypatch.setattr(output, "PNG_FAST_TEXELS", 100)
    fast = save_png16(tmp_path / "fast.png", img).read_bytes()
    assert fast != slow                                             # another deflater ...
    assert fast == save_png16(tmp_path / "again.png", img).read_bytes()   # ... deterministic
    assert fast == png_bytes(to_uint16(img))
    for data in (slow, fast):
        w, h, px, info = png.Reader(bytes=data).read_flat()
        assert np.array_equal(np.asarray(px, np.uint16).reshape(40, 30, 3), to_uint16(img))


def test_fine_command_bytes_do_not_depend_on_strips_or_threads(tmp_path, monkeypatch):
    from skinwrinkles.cli import main
    from skinwrinkles.commands import fine
    from skinwrinkles.io.meshes import save_mesh
    uv, F = grid(8)
    V = np.concatenate([uv * 40.0, np.zeros((len(uv), 1))], 1)
    save_mesh(tmp_path / "patch.obj", V, F)
    (tmp_path / "patch.toml").write_text("""
[scene]
name = "patch"
seed = 5
[part]
mesh = "patch.obj"
[mapping]
method = "planar"
[[field]]
[[field.vectors]]
vertex = 0
angle = 20
magnitude = 0.6
[[field]]
[[field.vectors]]
vertex = 0
angle = 110
magnitude = 0.4
[fine]
size = 80
""")

    def run(name):
        out = tmp_path / name
        assert main(["fine", str(tmp_path / "patch.toml"), "--out", str(out), "--quiet",
                     "--exr"]) == 0
        return {p.name: p.read_bytes() for p in out.iterdir()
                if p.suffix in (".png", ".exr")}

    base = run("a")
    assert len(base) == 12
    monkeypatch.setattr(fine, "_rows", lambda H, W, channels=1: [(r, min(r + 3, H))
                                                                  for r in range(0, H, 3)])
    monkeypatch.setattr(fine.os, "cpu_count", lambda: 1)
    assert run("b") == base
