"""Furrow carving (Section 5.2) and Equation 1: the paper's properties on the output."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import uv_cylinder as cylinder
from conftest import uv_grid as grid
from skinwrinkles.core.errors import SceneError
from skinwrinkles.wrinkles.furrows import (FurrowParams, carve, carve_all, carve_furrows,
                                  dominant_orientation, equation1, normal_map, superimpose)
from skinwrinkles.core.params import from_mapping
from skinwrinkles.texture.raster import triangle_index_image


def uniform(uv, angle, m):
    return np.tile([m * math.cos(angle), m * math.sin(angle)], (len(uv), 1))


SIZE = 256
P = FurrowParams(size=SIZE, reference_size=SIZE)   # the 512 px lengths, on a 256 image


def angle_diff(a, b):
    d = abs(a - b) % math.pi
    return min(d, math.pi - d)


@pytest.mark.parametrize("deg", [0, 30, 75, 120, 160])
def test_dominant_orientation_follows_the_field(deg):
    uv, F = grid(6)
    r = carve(uv, F, uniform(uv, math.radians(deg), 0.6), SIZE, seed=1, params=P)
    ang, coh = dominant_orientation(r.height, r.mask)
    assert math.degrees(angle_diff(ang, math.radians(deg))) < 10
    assert coh > 0.3


def test_orientation_measure_can_tell_wrong_angles():
    uv, F = grid(6)
    r = carve(uv, F, uniform(uv, math.radians(30), 0.6), SIZE, seed=1, params=P)
    ang, _ = dominant_orientation(r.height, r.mask)
    assert math.degrees(angle_diff(ang, math.radians(80))) > 30


def _proper_crossings(segs):
    """Pairs of segments of different furrows whose interiors cross."""
    p = segs[:, None, :2]
    q = segs[:, None, 2:4]
    r = segs[None, :, :2]
    s = segs[None, :, 2:4]

    def orient(a, b, c):
        return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - \
               (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
    o1, o2 = orient(p, q, r), orient(p, q, s)
    o3, o4 = orient(r, s, p), orient(r, s, q)
    eps = 1e-9
    cross = (o1 * o2 < -eps) & (o3 * o4 < -eps)
    other = segs[:, None, 4] != segs[None, :, 4]
    return np.argwhere(cross & other)


def test_crossing_detector_finds_a_crossing():
    segs = np.array([[0, 0, 10, 10, 0], [0, 10, 10, 0, 1], [20, 0, 30, 0, 2]], float)
    assert len(_proper_crossings(segs)) == 2   # (0, 1) and (1, 0)


def test_no_furrow_crosses_another_and_meetings_end_furrows():
    uv, F = grid(4)
    # a swirling field makes furrows of one family run into each other
    fv = np.stack([np.cos(6 * uv[:, 1]), np.sin(6 * uv[:, 0])], 1) * 0.7
    r = carve(uv, F, fv, 160, seed=3, params=dataclasses.replace(P, size=160, reference_size=160))
    segs = r.segments[np.hypot(*(r.segments[:, 2:4] - r.segments[:, :2]).T) > 1e-9]
    assert len(segs) > 200
    assert len(_proper_crossings(segs)) == 0
    # furrows do meet: many end within a core width of another furrow's texels
    fid = r.furrow_id
    ends = 0
    for x0, y0, x1, y1, own in segs[:, :5]:   # (then depth and width)
        i, j = int(y1), int(x1)
        win = fid[max(i - 2, 0):i + 3, max(j - 2, 0):j + 3]
        if ((win >= 0) & (win != own)).any():
            ends += 1
    assert ends > 20


def test_magnitude_makes_furrows_longer_deeper_wider_and_sparser():
    uv, F = grid(6)
    stats = []
    for m in (0.15, 0.5, 0.85):
        r = carve(uv, F, uniform(uv, 0.0, m), SIZE, seed=2, params=P)
        seg = r.segments
        lengths = np.bincount(seg[:, 4].astype(int), weights=np.hypot(seg[:, 2] - seg[:, 0],
                                                                      seg[:, 3] - seg[:, 1]))
        depth = 1.0 - r.height.min()
        carved = (r.height < 0.999).mean()
        # spacing: furrows crossed along columns (the field runs along rows)
        cut = r.height < 1 - 0.5 * depth
        crossings = (cut[1:] & ~cut[:-1]).sum() / SIZE
        stats.append((np.median(lengths), depth, carved / max(lengths.sum(), 1), SIZE / crossings))
    stats = np.array(stats)
    assert (np.diff(stats[:, 0]) > 0).all(), stats     # longer
    assert (np.diff(stats[:, 1]) > 0).all(), stats     # deeper
    assert (np.diff(stats[:, 2]) > 0).all(), stats     # wider (carved area per length)
    assert (np.diff(stats[:, 3]) > 0).all(), stats     # further apart


def test_depth_combines_by_min_not_by_adding():
    uv, F = grid(4)
    m = 0.5
    r = carve(uv, F, uniform(uv, 0.4, m), SIZE, seed=0, params=P)
    depth = equation1(m, P, SIZE)["I"]
    assert r.height.min() >= 1 - depth - 1e-9
    assert r.height.min() <= 1 - 0.98 * depth
    flat = dataclasses.replace(P, profile="flat")
    rf = carve(uv, F, uniform(uv, 0.4, m), SIZE, seed=0, params=flat)
    assert rf.height.min() == pytest.approx(1 - depth)
    # a flat line has many texels at full depth; the smooth profile few
    full = lambda h: (h < 1 - 0.95 * depth).sum()  # noqa: E731
    assert full(rf.height) > 2 * full(r.height)


def test_no_furrow_starts_outside_the_mesh_and_the_mesh_is_covered():
    uv, F = grid(6, 0.0, 1.0)
    keep = np.linalg.norm(uv[F].mean(1) - 0.5, axis=1) < 0.4     # a disk-like patch
    F = F[keep]
    r = carve(uv, F, uniform(uv, 1.0, 0.5), SIZE, seed=5, params=P)
    tri = triangle_index_image(uv, F, SIZE)
    i = r.starts[:, 1].astype(int)
    j = r.starts[:, 0].astype(int)
    assert (tri[i, j] >= 0).all()
    assert r.random_furrows > 0 and r.n_furrows > r.random_furrows
    # after the scan every mapped texel is occupied; outside stays forbidden
    assert r.occupancy.all()
    # nothing is carved far from the mesh
    from scipy.ndimage import binary_dilation
    near = binary_dilation(r.mask, iterations=6)
    assert (r.height[~near] == 1.0).all()


def test_same_seed_same_bytes_other_seed_other_pattern():
    uv, F = grid(5)
    fv = uniform(uv, 0.7, 0.5)
    h1, o1 = carve_furrows(uv, F, fv, 128, seed=11, params=P)
    h2, o2 = carve_furrows(uv, F, fv, 128, seed=11, params=P)
    h3, _ = carve_furrows(uv, F, fv, 128, seed=12, params=P)
    assert h1.tobytes() == h2.tobytes() and o1.tobytes() == o2.tobytes()
    assert h1.tobytes() != h3.tobytes()
    assert h1.shape == (128, 128) and h1.dtype == np.float32 and o1.dtype == bool
    assert 0.0 <= h1.min() and h1.max() <= 1.0


def test_fields_use_different_streams():
    uv, F = grid(4)
    fv = uniform(uv, 0.7, 0.5)
    a, b = carve_all(uv, F, [fv, fv], 128, seed=0, params=P)
    assert a.height.tobytes() != b.height.tobytes()


def test_cylinder_has_no_seam_at_u0():
    uv, F = cylinder(12, 4)
    r = carve(uv, F, uniform(uv, 0.15, 0.7), SIZE, seed=4, params=P, wrap_u=True)
    h = r.height
    assert r.mask.all()
    seam = np.abs(h[:, 0] - h[:, -1]).mean()
    inner = np.mean([np.abs(h[:, k] - h[:, k + 1]).mean() for k in range(0, SIZE - 1, 7)])
    assert seam < 1.6 * inner + 1e-3
    # furrows do run across the seam
    x = r.segments[:, [0, 2]]
    assert ((x < 0) | (x > SIZE)).any()
    # the same patch without wrapping shows the seam: furrows stop at u = 0/1
    r2 = carve(uv, F, uniform(uv, 0.15, 0.7), SIZE, seed=4, params=P, wrap_u=False)
    x2 = r2.segments[:, [0, 2]]
    assert not ((x2 < -1) | (x2 > SIZE + 1)).any()


def test_pattern_scales_with_size():
    uv, F = grid(4)
    p = FurrowParams()
    fv = uniform(uv, 0.3, 0.5)
    n = [carve(uv, F, fv, s, seed=0, params=p).n_furrows for s in (256, 512)]
    assert abs(n[0] - n[1]) < 0.25 * n[1]


@settings(max_examples=40, deadline=None)
@given(m1=st.floats(0, 1), m2=st.floats(0, 1))
def test_equation1_is_monotone_in_m(m1, m2):
    lo, hi = min(m1, m2), max(m1, m2)
    a, b = equation1(lo), equation1(hi)
    for k in ("N", "D", "I", "Wh", "Wo"):
        assert b[k] >= a[k]
    ta, tb = equation1(lo, r=0.9)["theta"], equation1(hi, r=0.9)["theta"]
    assert abs(tb) <= abs(ta) + 1e-12


def test_equation1_defaults_are_the_spec_ramps():
    e0, e1 = equation1(0.0), equation1(1.0)
    assert (e0["N"], e1["N"]) == (2, 30)
    assert (e0["D"], e1["D"], e0["Wh"], e1["Wh"], e0["Wo"], e1["Wo"]) == (3, 10, 1.5, 3.5, 6, 16)
    assert equation1(0.0, r=1.0)["theta"] == pytest.approx(math.pi / 4)
    assert equation1(0.5, size=1024)["D"] == pytest.approx(13.0)


def test_scene_table_is_validated():
    p = from_mapping(FurrowParams, {"size": 1024, "profile": "flat"}, where="fine")
    assert p.size == 1024 and p.profile == "flat"
    with pytest.raises(SceneError):
        from_mapping(FurrowParams, {"d_min": 12.0, "d_max": 4.0}, where="fine")
    with pytest.raises(SceneError):
        from_mapping(FurrowParams, {"profile": "round"}, where="fine")
    with pytest.raises(SceneError):
        from_mapping(FurrowParams, {"size": 8}, where="fine")


def test_normal_map_convention():
    size = 32
    flat = normal_map(np.ones((size, size)))
    np.testing.assert_allclose(flat, np.broadcast_to([0.5, 0.5, 1.0], flat.shape))
    j, i = np.meshgrid(np.arange(size), np.arange(size))
    up_u = normal_map(j / size)                 # height grows with u
    up_v = normal_map(1 - i / size)             # height grows with v (row 0 is v = 1)
    assert (up_u[..., 0] < 0.5).all() and np.allclose(up_u[..., 1], 0.5)
    assert (up_v[..., 1] < 0.5).all() and np.allclose(up_v[..., 0], 0.5)
    n = normal_map(np.random.default_rng(0).random((size, size)), depth_px=3.0) * 2 - 1
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0)
    per = normal_map(np.tile(np.sin(2 * np.pi * (j + 0.5) / size), 1), wrap_u=True)
    assert abs(per[:, 0, 0] - per[:, 1, 0]).max() < 0.05


def test_superimpose():
    h1 = np.array([[1.0, 0.7, 0.4]])
    h2 = np.array([[0.8, 0.7, 0.4]])
    np.testing.assert_allclose(superimpose(h1, h2), [[0.8, 0.4, 0.0]])
    np.testing.assert_allclose(superimpose(h1, h2, "min"), [[0.8, 0.7, 0.4]])


def test_fine_command_writes_the_maps_and_the_record(tmp_path):
    import json

    from PIL import Image

    from skinwrinkles.cli import main
    from skinwrinkles.io.meshes import save_mesh
    uv, F = grid(8)
    V = np.concatenate([uv * 40.0, np.zeros((len(uv), 1))], 1)
    save_mesh(tmp_path / "patch.obj", V, F)
    (tmp_path / "patch.toml").write_text("""
[scene]
name = "patch"
seed = 3
[part]
mesh = "patch.obj"
[mapping]
method = "planar"
[[field]]
[[field.vectors]]
vertex = 0
angle = 20
magnitude = 0.5
[[field]]
[[field.vectors]]
vertex = 0
angle = 110
magnitude = 0.5
[fine]
size = 96
""")
    out = tmp_path / "out"
    assert main(["fine", str(tmp_path / "patch.toml"), "--out", str(out), "--quiet"]) == 0
    for name in ("height_1.png", "height_2.png", "height.png", "normal.png"):
        head = (out / name).read_bytes()[:26]
        assert head[24] == 16                                   # IHDR bit depth: 16-bit
        assert int.from_bytes(head[16:20], "big") == int.from_bytes(head[20:24], "big") == 96
    assert np.array(Image.open(out / "preview_height.png")).dtype == np.uint8
    rec = json.loads((out / "fine.json").read_text())
    assert rec["seed"] == 3 and rec["size"] == 96 and len(rec["fields"]) == 2
    assert rec["furrows"] == sum(f["furrows"] for f in rec["fields"]) > 0
    assert {"carve_s", "texture_space_s"} <= set(rec["timings"]["timings_s"])
    assert rec["params"]["profile"] == "smooth"
    first = (out / "height.png").read_bytes()
    assert main(["fine", str(tmp_path / "patch.toml"), "--out", str(out), "--quiet"]) == 0
    assert (out / "height.png").read_bytes() == first          # same seed, same bytes
    assert main(["fine", str(tmp_path / "patch.toml"), "--out", str(out), "--quiet",
                 "--size", "8"]) == 2                           # out of range: one line, exit 2


def test_non_finite_field_is_refused():
    from skinwrinkles.core.errors import MeshError
    uv, F = grid(2)
    fv = uniform(uv, 0.0, 0.5)
    fv[3, 0] = np.nan
    with pytest.raises(MeshError):
        carve_furrows(uv, F, fv, 32)
    with pytest.raises(ValueError):
        carve_furrows(uv, F, fv[:4], 32)


def test_zero_field_and_empty_map_terminate():
    uv, F = grid(3)
    h, occ = carve_furrows(uv, F, np.zeros((len(uv), 2)), 64, params=P)
    assert (h == 1.0).all() and occ.all()          # nothing to carve, every start point tried
    h, occ = carve_furrows(uv * 0.0 + 2.0, F, uniform(uv, 0, 0.5), 64)   # maps outside [0,1]^2
    assert (h == 1.0).all()


def test_threads_do_not_change_the_result():
    uv, F = grid(4)
    fields = [uniform(uv, 0.3, 0.5), uniform(uv, 1.6, 0.4)]
    seen = []
    a = carve_all(uv, F, fields, 128, seed=9, params=P, workers=1)
    b = carve_all(uv, F, fields, 128, seed=9, params=P, workers=2, progress=seen.append)
    for x, y in zip(a, b):
        assert x.height.tobytes() == y.height.tobytes()
    assert seen and seen[-1] == pytest.approx(1.0) and all(0 <= f <= 1 for f in seen)


@settings(max_examples=12, deadline=None)
@given(angle=st.floats(0, 2 * math.pi), m=st.floats(0.0, 1.0), seed=st.integers(0, 2**32 - 1),
       wrap=st.booleans())
def test_carving_invariants(angle, m, seed, wrap):
    uv, F = cylinder(8, 3) if wrap else grid(3)
    p = dataclasses.replace(P, size=80, reference_size=80)
    r = carve(uv, F, uniform(uv, angle, m), 80, seed=seed, params=p, wrap_u=wrap)
    assert 0.0 <= r.height.min() and r.height.max() <= 1.0
    # depth by min (float32 heights: each rounded once, within half a step of 2^-24)
    assert r.height.min() >= 1 - equation1(m, p, 80)["I"] - 2.0 ** -25 - 1e-12
    assert r.occupancy.all()                                           # the scan covers all
    tri = triangle_index_image(uv, F, 80, wrap)
    assert (tri[r.starts[:, 1].astype(int), r.starts[:, 0].astype(int) % 80] >= 0).all()
    segs = r.segments[np.hypot(*(r.segments[:, 2:4] - r.segments[:, :2]).T) > 1e-9]
    if not wrap:   # (wrapped segments may reach past u = 1; their crossings need unwrapping)
        assert len(_proper_crossings(segs)) == 0


def test_exr_files_decode_to_the_same_floats(tmp_path):
    import subprocess

    import imageio_ffmpeg

    from skinwrinkles.io.output import exr_bytes
    rng = np.random.default_rng(0)
    ff = imageio_ffmpeg.get_ffmpeg_exe()
    for img, fmt in ((rng.random((9, 13)), "grayf32le"), (rng.random((9, 13, 3)), "gbrpf32le")):
        (tmp_path / "x.exr").write_bytes(exr_bytes(img))
        out = subprocess.run([ff, "-v", "error", "-i", str(tmp_path / "x.exr"), "-f", "rawvideo",
                              "-pix_fmt", fmt, "-"], capture_output=True, check=True).stdout
        got = np.frombuffer(out, "<f4")
        if img.ndim == 3:
            g, b, r = got.reshape(3, 9, 13)
            got = np.stack([r, g, b], -1)
        np.testing.assert_array_equal(got.reshape(img.shape), img.astype(np.float32))
