"""Several body parts (Section 5.4): the strip's fields and heights carry over; no seam."""

import math

import numpy as np
import pytest

from skinwrinkles.core.errors import SceneError
from skinwrinkles.wrinkles.furrows import FurrowParams, carve_all
from skinwrinkles.wrinkles.multipart import (CarvedPart, MultiPartSpec, carve_after, seam_difference, 
                                    shared_triangles, strip_triangles, transfer)
from skinwrinkles.core.params import from_mapping


def plane(nx=30, ny=12, w=10.0, h=4.0):
    x, y = np.meshgrid(np.linspace(0, w, nx + 1), np.linspace(0, h, ny + 1))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    idx = np.arange(V.shape[0]).reshape(ny + 1, nx + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return V, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def part(V, F, keep):
    """Sub-mesh of the triangles ``keep``; returns V, F, base ids (the global ids)."""
    Fk = F[keep]
    used = np.unique(Fk)
    remap = np.full(len(V), -1)
    remap[used] = np.arange(len(used))
    return V[used], remap[Fk], used


@pytest.fixture(scope="module")
def two_parts():
    V, F = plane()
    cx = V[F].mean(1)[:, 0]
    Va, Fa, ba = part(V, F, cx < 6.0)          # A: x in [0, 6]
    Vb, Fb, bb = part(V, F, cx > 4.0)          # B: x in [4, 10]; strip x in [4, 6]
    uva = np.stack([Va[:, 0] / 6, Va[:, 1] / 6 + 1 / 6], 1)
    uvb = np.stack([Vb[:, 1] / 6 + 1 / 6, (Vb[:, 0] - 4) / 6], 1)   # rotated by 90 degrees
    ang, m = math.radians(30), 0.6
    fa1 = np.tile([m * math.cos(ang), m * math.sin(ang)], (len(Va), 1))
    fa2 = np.tile([m * math.cos(ang + 1.3), m * math.sin(ang + 1.3)], (len(Va), 1))
    size = 192
    p = FurrowParams(size=size, reference_size=size)
    res = carve_all(uva, Fa, [fa1, fa2], size, seed=0, params=p)
    A = CarvedPart(V=Va, F=Fa, uv=uva, wrap_u=False, base_ids=ba, fields=[fa1, fa2],
                   results=res, params=p, strip=np.flatnonzero(Va[:, 0] >= 4 - 1e-9))
    strip_b = np.flatnonzero(Vb[:, 0] <= 6 + 1e-9)
    B, tr = carve_after(A, Vb, Fb, uvb, bb, size, seed=1, params=p, strip_b=strip_b)
    return A, B, tr, (Vb, Fb, uvb, bb, strip_b, p, size, ang, m)


def test_shared_triangles_match_corner_by_corner(two_parts):
    A, B, tr, _ = two_parts
    assert len(tr.tb) == 2 * 6 * 12                   # 6 columns of cells in x in [4, 6]
    np.testing.assert_array_equal(A.base_ids[np.take_along_axis(A.F[tr.ta], tr.perm, 1)],
                                  B.base_ids[B.F[tr.tb]])


def test_strip_triangles_and_shuffled_corners():
    V, F = plane(4, 2)
    Fb = F[:, [1, 2, 0]]                              # same triangles, corners rotated
    ta, tb, perm = shared_triangles(F, np.arange(len(V)), Fb, np.arange(len(V)))
    assert len(ta) == len(F)
    np.testing.assert_array_equal(np.take_along_axis(F[ta], perm, 1), Fb[tb])
    assert len(strip_triangles(F, np.array([0, 1, 5, 6]))) == 2


def test_direction_carries_over_through_the_maps(two_parts):
    A, B, tr, (Vb, Fb, uvb, bb, strip_b, p, size, ang, m) = two_parts
    # B's texture space is A's turned by 90 degrees: the skin direction (cos, sin)
    # becomes (sin, cos) there, with A's magnitude; the whole field follows
    want = m * np.array([math.sin(ang), math.cos(ang)])
    np.testing.assert_allclose(tr.field_vectors[0], np.broadcast_to(want, tr.field_vectors[0].shape),
                               atol=1e-9)
    np.testing.assert_allclose(B.fields[0], np.broadcast_to(want, B.fields[0].shape), atol=1e-6)


def test_heights_on_the_strip_start_from_the_first_part(two_parts):
    A, B, tr, _ = two_parts
    assert tr.texels > 0
    init = tr.inits[0]
    assert (init.height < 0.9).any() and init.carved.any()
    # the strip starts occupied (A covered it), so B starts no furrow there
    assert init.occupancy.sum() >= 0.95 * tr.texels


def test_no_visible_seam(two_parts):
    A, B, tr, (Vb, Fb, uvb, bb, strip_b, p, size, ang, m) = two_parts
    s = seam_difference(A, B, n_points=5000, seed=0)
    # the same part carved without the transfer: an independent pattern on the strip
    alone = carve_all(uvb, Fb, B.fields, size, seed=1, params=p)
    B0 = CarvedPart(V=Vb, F=Fb, uv=uvb, wrap_u=False, base_ids=bb, fields=B.fields,
                    results=alone, params=p, strip=strip_b)
    s0 = seam_difference(A, B0, n_points=5000, seed=0)
    assert s["triangles"] == len(tr.tb)
    # next to B's own edge B's map is A's copy: they agree best there
    assert s["mean_abs_at_second_part_edge"] <= s["mean_abs_at_first_part_edge"] + 0.01
    assert s["mean_abs"] < 0.25 * s0["mean_abs"], (s, s0)
    assert s0["mean_abs"] > 0.05


def test_pixel_scale_matches_millimetres():
    V, F = plane(10, 4)
    cx = V[F].mean(1)[:, 0]
    Va, Fa, ba = part(V, F, cx < 6.0)
    Vb, Fb, bb = part(V, F, cx > 4.0)
    uva = np.stack([Va[:, 0] / 6, Va[:, 1] / 6], 1)
    uvb = np.stack([(Vb[:, 0] - 4) / 12, Vb[:, 1] / 12], 1)     # B: texels twice as large in mm
    f = np.tile([0.5, 0.0], (len(Va), 1))
    p = FurrowParams(size=64)
    A = CarvedPart(V=Va, F=Fa, uv=uva, wrap_u=False, base_ids=ba, fields=[f],
                   results=carve_all(uva, Fa, [f], 64, params=p), params=p)
    tr = transfer(A, uvb, Fb, bb, 64, V_b=Vb)
    assert tr.pixel_scale == pytest.approx(0.5 * p.scale(64), rel=1e-6)


def test_spec_table():
    s = from_mapping(MultiPartSpec, {"from_scene": "hand", "strip": "shared_hand",
                                     "strip_source": "shared_forearm"}, where="multipart")
    assert s.enabled and not MultiPartSpec().enabled
    with pytest.raises(SceneError):
        from_mapping(MultiPartSpec, {"strip_sauce": "x"}, where="multipart")


def test_furrows_cut_by_the_first_part_edge_grow_on(two_parts):
    A, B, tr, (Vb, Fb, uvb, bb, strip_b, p, size, ang, m) = two_parts
    seeds = tr.inits[0].seeds
    assert len(seeds) > 5                       # A's furrows run across its edge x = 6
    # (seeds past the strip's two lateral ends lie off B's mesh too, and grow nothing)
    assert B.results[0].seeded_furrows >= 0.4 * len(seeds)
    from skinwrinkles.texture.raster import pixel_to_uv, sample_image
    at_seeds = sample_image(B.results[0].height, pixel_to_uv(seeds, size))
    # the paper's copy alone leaves those furrows ending at A's edge: no groove there
    plain = transfer(A, uvb, Fb, bb, size, strip_b=strip_b, V_b=Vb, continue_furrows=False)
    assert plain.inits[0].seeds is None
    from skinwrinkles.wrinkles.furrows import carve_all
    B0 = carve_all(uvb, Fb, B.fields, size, seed=1, params=p, inits=plain.inits)
    at_seeds0 = sample_image(B0[0].height, pixel_to_uv(seeds, size))
    assert at_seeds.mean() < at_seeds0.mean() - 0.1, (at_seeds.mean(), at_seeds0.mean())


@pytest.mark.slow
def test_bundled_hand_and_forearm_have_no_seam(tmp_path):
    from skinwrinkles.gallery import fine
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session.carving import carve_scene
    cs = carve_scene(load_scene("forearm"), size=256)
    assert cs.first is not None and cs.seam["triangles"] > 0
    B = cs.part
    alone = carve_all(B.uv, B.F, B.fields, 256, seed=0, params=B.params)
    B0 = CarvedPart(V=B.V, F=B.F, uv=B.uv, wrap_u=B.wrap_u, base_ids=B.base_ids,
                    fields=B.fields, results=alone, params=B.params, strip=B.strip)
    s0 = seam_difference(cs.first.part, B0)
    assert cs.seam["mean_abs"] < 0.25 * s0["mean_abs"]
    figs, times = fine.make(tmp_path, quick=True)
    assert {f.key for f in figs} == {"6", "seam"}
    assert all((tmp_path / f.file).is_file() for f in figs)
    assert times and times[0].paper == "about 10 s"
