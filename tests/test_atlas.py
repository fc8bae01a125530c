"""texture.atlas: xatlas charts for a closed mesh without UVs (a scanned hand and forearm).

The closed mesh is the bundled ``hand_arm`` (the left hand with the forearm, cut below the
elbow and capped: no planar or cylindrical map of it is one-to-one), and a bumpy
icosphere "scan" written in metres.
"""

import numpy as np
import pytest

from skinwrinkles.mesh.geometry import split_at_seams
from skinwrinkles.mesh.parts import load_part
from skinwrinkles.texture.atlas import atlas_map
from skinwrinkles.texture.quality import jacobian_scale, signed_areas

SIZE, PAD = 256, 2


@pytest.fixture(scope="module")
def hand_arm():
    p = load_part("hand_arm")
    V, F = np.asarray(p.V, float), np.asarray(p.F, np.int64)
    return V, F, atlas_map(V, F, size=SIZE, padding=PAD)


def _closed(F):
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    return bool((np.unique(e, axis=0, return_counts=True)[1] == 2).all())


def test_every_triangle_mapped_none_flipped_inside_the_unit_square(hand_arm):
    V, F, (UV, FUV, rep) = hand_arm
    assert _closed(F)                                     # the case the other maps cannot do
    assert FUV.shape == F.shape and UV.shape[1] == 2 and FUV.max() == len(UV) - 1
    sa = signed_areas(UV[FUV])
    assert (sa > 0).all()                                 # counter-clockwise as in 3D, none zero
    assert rep.flipped == 0 and rep.unmapped == 0
    assert rep.quality["one_to_one"] and rep.quality["overlapping"] == 0
    assert (UV >= 0).all() and (UV <= 1).all()
    assert rep.charts == len(np.unique(rep.chart_of_face)) > 1 and (rep.chart_of_face >= 0).all()
    # the render mesh split at the chart seams is the welded surface, corner for corner
    Fs, vertex_of, uv_of = split_at_seams(F, FUV)
    np.testing.assert_array_equal(vertex_of[Fs], F)
    np.testing.assert_array_equal(UV[uv_of][Fs], UV[FUV])
    # a chart is one connected UV island: its corners' UV rows are its own
    for c in range(rep.charts):
        rows = np.unique(FUV[rep.chart_of_face == c])
        others = np.unique(FUV[rep.chart_of_face != c])
        assert not np.intersect1d(rows, others).size


def test_charts_are_padded_apart_in_texels(hand_arm):
    """Texels touched by two charts: none, even after growing each chart by PAD - 1 texels."""
    V, F, (UV, FUV, rep) = hand_arm
    w = np.array([(a, b, 1 - a - b) for a in np.linspace(0, 1, 9) for b in np.linspace(0, 1, 9)
                  if a + b <= 1])
    pts = np.einsum("sk,mkd->msd", w, UV[FUV]) * SIZE          # samples finer than a texel
    tex = np.clip(np.floor(pts).astype(np.int64), 0, SIZE - 1)
    chart = np.broadcast_to(rep.chart_of_face[:, None], tex.shape[:2])
    grow = PAD - 1
    keys = []
    for dx in range(-grow, grow + 1):
        for dy in range(-grow, grow + 1):
            x, y = tex[..., 0] + dx, tex[..., 1] + dy
            ok = (x >= 0) & (x < SIZE) & (y >= 0) & (y < SIZE)
            keys.append(((x * SIZE + y) * rep.charts + chart)[ok])
    cell_chart = np.unique(np.concatenate(keys))             # (texel, chart) pairs
    _, per_texel = np.unique(cell_chart // rep.charts, return_counts=True)
    clash = int((per_texel > 1).sum())
    assert clash == 0
    assert 0.3 < rep.utilization <= 1.0


def test_one_texel_density_on_every_chart(hand_arm):
    V, F, (UV, FUV, rep) = hand_arm
    Fs, vertex_of, uv_of = split_at_seams(F, FUV)
    js = jacobian_scale(V[vertex_of], Fs, UV[uv_of])          # mm per texture unit
    assert np.isfinite(js).all()
    a3 = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    big = [c for c in range(rep.charts) if a3[rep.chart_of_face == c].sum() > 0.01 * a3.sum()]
    per_chart = np.array([np.median(js[rep.chart_of_face == c]) for c in big])
    assert len(big) >= 3
    assert per_chart.max() / per_chart.min() < 1.3              # charts packed at one scale
    assert rep.scale_spread < 1.5
    assert rep.texel_mm == pytest.approx(np.median(js) / SIZE)
    # the hand and forearm (about 30 cm long) in a 256 texel atlas: about a millimetre a texel
    assert 0.3 < rep.texel_mm < 3.0


def test_deterministic_and_unit_free():
    """The same mesh twice, and in metres instead of millimetres: the same atlas."""
    import trimesh
    s = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    V = np.asarray(s.vertices) * (1 + 0.25 * np.sin(3 * s.vertices[:, [1]]) * np.cos(
        2 * s.vertices[:, [2]])) * [0.04, 0.05, 0.12]            # a bumpy "scan", metres
    F = np.asarray(s.faces)
    a = atlas_map(V, F, size=128, padding=1)
    b = atlas_map(V, F, size=128, padding=1)
    mm = atlas_map(V * 1000.0, F, size=128, padding=1)
    for other in (b, mm):
        np.testing.assert_array_equal(other[1], a[1])
        np.testing.assert_allclose(other[0], a[0], atol=1e-6)
    assert a[2].flipped == 0 and a[2].unmapped == 0 and a[2].quality["one_to_one"]
    assert mm[2].texel_mm == pytest.approx(1000 * a[2].texel_mm, rel=1e-4)


def test_bad_arguments_are_value_errors():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    with pytest.raises(ValueError):
        atlas_map(V, F, size=8)
    with pytest.raises(ValueError):
        atlas_map(V, F, padding=-1)
    with pytest.raises(ValueError):
        atlas_map(V, np.array([[0, 1, 5]]))
    with pytest.raises(ValueError):
        atlas_map(np.zeros((3, 3)), F)                          # no area


def test_a_closed_scan_without_uvs_maps_and_wrinkles_by_atlas(tmp_path):
    """mapping.method = "atlas": the closed hand and forearm, in metres, without UVs, gets
    charts and carves its fine wrinkles with no manual cutting; one vector per field is
    enough, since the fields are interpolated on the welded surface across the charts."""
    import json
    from PIL import Image
    from skinwrinkles.cli import main
    from skinwrinkles.io.meshes import write_obj
    from skinwrinkles.mesh.parts import load_part
    p = load_part("hand_arm")
    write_obj(tmp_path / "scan.obj", p.V / 1000.0, p.F)
    c = p.V[np.argmax(p.V[:, 1])]
    (tmp_path / "s.toml").write_text(
        '[scene]\nname = "scan"\n[part]\nmesh = "scan.obj"\nunit = "m"\n'
        '[mapping]\nmethod = "atlas"\n'
        '[[field]]\nname = "a"\n[[field.vectors]]\n'
        f'near_point = [{c[0]}, {c[1]}, {c[2]}]\nangle = 0.0\nmagnitude = 0.5\n'
        '[[field]]\nname = "b"\n[[field.vectors]]\n'
        f'near_point = [{c[0]}, {c[1]}, {c[2]}]\nangle = 90.0\nmagnitude = 0.5\n'
        '[fine]\nsize = 128\n')
    assert main(["map", str(tmp_path / "s.toml"), "--out", str(tmp_path / "m"),
                 "--no-pictures"]) == 0
    rec = json.loads((tmp_path / "m" / "map.json").read_text())
    assert "flipped" not in json.dumps(rec) or '"flipped": 0' in json.dumps(rec)
    assert main(["fine", str(tmp_path / "s.toml"), "--out", str(tmp_path / "f"), "--quiet"]) == 0
    h = np.asarray(Image.open(tmp_path / "f" / "height.png")).astype(float)
    assert h.std() > 0                                   # furrows were carved
