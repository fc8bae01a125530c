"""Wrinkles from motion (issue 15): compression analysis, fields, traced wrinkles, the command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skinwrinkles.inference.compression import (aggregate, compression, principal_stretches,
                                                stretch_along, triangle_metrics)
from skinwrinkles.inference.infer import InferOptions, infer
from skinwrinkles.inference.tracing import bezier_error_mm, fit_beziers


def grid_mesh(n: int = 11, size: float = 40.0):
    x, y = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    i = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    F = np.concatenate([np.stack([i, i + 1, i + n + 1], 1), np.stack([i, i + n + 1, i + n], 1)])
    return V, F.astype(np.int64), V[:, :2] / size


def rotation(a: float, b: float, c: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    return Rotation.from_euler("xyz", [a, b, c]).as_matrix()


angles = st.floats(-np.pi, np.pi, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(k=st.floats(0.3, 1.5), phi=angles, a=angles, b=angles, c=angles)
def test_uniform_squeeze_gives_the_exact_stretch(k, phi, a, b, c):
    # squeeze the patch by k along an in-plane direction phi, then move it rigidly
    V, F, UV = grid_mesh(5)
    d = np.array([np.cos(phi), np.sin(phi), 0.0])
    S = np.eye(3) + (k - 1.0) * np.outer(d, d)
    P = V @ S.T @ rotation(a, b, c).T + [3.0, -2.0, 7.0]
    comp = compression(V, F, UV, P)
    s = comp.stretch[0]
    assert np.allclose(s[:, 0], min(k, 1.0), atol=1e-9)
    assert np.allclose(s[:, 1], max(k, 1.0), atol=1e-9)
    if abs(k - 1.0) > 1e-3:     # the UV direction of the squeeze (UV is x/40, y/40: same angles)
        j = 0 if k < 1 else 1
        D = comp.directions[0, :, j]
        assert np.allclose(np.abs(D @ d[:2]), 1.0, atol=1e-7)
        assert np.allclose(comp.compression[0], max(1.0 - k, 0.0), atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(a=angles, b=angles, c=angles, shear=st.floats(-0.5, 0.5))
def test_a_rigid_motion_gives_no_stretch_on_any_map(a, b, c, shear):
    V, F, UV = grid_mesh(5)
    UV = UV @ np.array([[1.0, shear], [0.0, 1.0]]) * 0.5 + 0.1   # a skewed map: still none
    P = V @ rotation(a, b, c).T - [1.0, 2.0, 3.0]
    comp = compression(V, F, UV, P)
    assert np.allclose(comp.stretch, 1.0, atol=1e-9)
    assert np.allclose(comp.compression, 0.0, atol=1e-9)
    assert np.allclose(comp.C, np.eye(2), atol=1e-9)


def test_principal_stretches_solve_the_generalised_problem():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(50, 2, 2))
    B = rng.normal(size=(50, 2, 2))
    G0 = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(2)
    G1 = B @ np.swapaxes(B, 1, 2) + 0.1 * np.eye(2)
    s, D = principal_stretches(G0, G1)
    assert (s[:, 0] <= s[:, 1] + 1e-12).all()
    for k in range(2):
        assert np.allclose(stretch_along(G0, G1, D[:, k]), s[:, k], rtol=1e-9)
    # the extremes: no direction stretches less than lambda_1 or more than lambda_2
    t = np.linspace(0, np.pi, 64)
    dirs = np.stack([np.cos(t), np.sin(t)], 1)
    all_s = np.stack([stretch_along(G0, G1, np.broadcast_to(d, (50, 2))) for d in dirs], 1)
    assert (all_s.min(1) >= s[:, 0] - 1e-9).all() and (all_s.max(1) <= s[:, 1] + 1e-9).all()


def test_triangle_metrics_are_per_pose():
    V, F, UV = grid_mesh(4)
    G = triangle_metrics(np.stack([V, 2 * V]), F, UV)
    assert G.shape == (2, len(F), 2, 2)
    assert np.allclose(G[1], 4 * G[0])
    assert np.allclose(G[0], 40.0 ** 2 * np.eye(2))


def test_aggregate_picks_the_pose_of_the_largest_compression():
    V, F, UV = grid_mesh(4)
    poses = [V * [0.9, 1, 1], V * [1, 0.7, 1], V * [1.1, 1, 1]]
    ag = aggregate(compression(V, F, UV, poses))
    assert (ag["pose"] == 1).all()
    assert np.allclose(ag["compression"], 0.3)
    assert np.allclose(np.abs(ag["direction"]), [0.0, 1.0], atol=1e-9)
    assert np.allclose(np.abs(ag["wrinkle_direction"]), [1.0, 0.0], atol=1e-9)


def test_infer_on_a_squeezed_square_runs_furrows_across_the_squeeze():
    V, F, UV = grid_mesh(21)
    pose = V * [1.0, 0.8, 1.0]                          # shortened by 20 % along v
    o = InferOptions(grid=128, wavelength=8.0, min_length=1.0)
    res = infer(V, F, UV, [pose], o)
    assert len(res.wrinkles) >= 2
    for iw in res.wrinkles:
        P = iw.polyline_uv
        assert np.ptp(P[:, 1]) < 0.02 < np.ptp(P[:, 0])             # along u
        assert iw.r == 0.0 and abs(iw.s_full - 0.2) < 0.02
        assert iw.control_points_uv.shape[1:] == (4, 2)
        assert iw.polyline.shape[1] == 3
    # spaced by the wavelength (8 mm = 0.2 in v): no two closer than half of it
    vs = np.sort([np.median(iw.polyline_uv[:, 1]) for iw in res.wrinkles])
    assert np.diff(vs).min() > 0.5 * 8.0 / 40.0
    # field 1 along u with m rising with the compression, field 2 crossing at 60 degrees
    f1, f2 = res.fields
    assert {round(abs(v.angle), 6) for v in f1.vectors} == {0.0}
    assert all(abs(abs(v.angle) - 60.0) < 1e-6 for v in f2.vectors)
    m = o.m_min + (o.m_max - o.m_min) * 0.2 / o.c_full
    assert all(abs(v.magnitude - round(m, 4)) < 1e-9 for v in f1.vectors)


def test_infer_without_compression_falls_back_and_traces_nothing():
    V, F, UV = grid_mesh(11)
    fallback = [np.tile([0.0, 0.5], (len(V), 1)), np.tile([0.3, 0.0], (len(V), 1))]
    res = infer(V, F, UV, [V * 1.1], InferOptions(grid=64), fallback_fields=fallback)
    assert res.wrinkles == []
    assert {v.angle for v in res.fields[0].vectors} == {90.0}
    assert {v.magnitude for v in res.fields[0].vectors} == {0.5}
    assert {v.angle for v in res.fields[1].vectors} == {0.0}


def test_rest_compression_gives_r():
    V, F, UV = grid_mesh(21)
    poses = [V * [1.0, 0.9, 1.0], V * [1.0, 0.8, 1.0]]   # the rest pose is already squeezed
    res = infer(V, F, UV, poses, InferOptions(grid=128, wavelength=8.0, min_length=1.0),
                rest_pose=0)
    assert res.wrinkles
    for iw in res.wrinkles:
        assert iw.pose == 1 and 0.4 < iw.r < 0.6     # 0.1 of 0.2


def test_bezier_fit_splits_to_the_tolerance():
    t = np.linspace(0.0, 1.0, 200)
    P = np.stack([0.1 + 0.8 * t, 0.5 + 0.03 * np.sin(4 * np.pi * t)], 1)   # two waves, 3 mm
    W = np.broadcast_to(100.0 ** 2 * np.eye(2), (len(P), 2, 2))           # 100 mm per unit
    pieces = fit_beziers(P, W, tol_mm=0.2)
    assert len(pieces) > 1
    assert np.allclose(pieces[0][0], P[0]) and np.allclose(pieces[-1][-1], P[-1])
    for a, b in zip(pieces[:-1], pieces[1:]):
        assert np.allclose(a[-1], b[0])
    err = np.min([bezier_error_mm(C, P, W) for C in pieces], axis=0)
    assert err.max() <= 0.2 + 1e-9
    # a straight line is one piece
    L = np.stack([t, 0.3 + 0.2 * t], 1)
    assert len(fit_beziers(L, W, tol_mm=0.2)) == 1


def test_bad_poses_are_refused():
    V, F, UV = grid_mesh(4)
    with pytest.raises(ValueError, match="poses"):
        compression(V, F, UV, V[:-1])
    bad = V.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        compression(V, F, UV, bad)


@pytest.fixture(scope="module")
def inferred(tmp_path_factory):
    """`skinwrinkles infer --rest --pose` on the ICT forehead and its smooth brow raise."""
    from skinwrinkles.cli import main
    from skinwrinkles.experiments.forehead import load_forehead
    from skinwrinkles.io.meshes import save_mesh
    d = tmp_path_factory.mktemp("infer")
    fh = load_forehead()
    save_mesh(d / "rest.obj", fh.V, fh.F)
    save_mesh(d / "pose.obj", fh.smooth, fh.F)
    out = d / "out"
    assert main(["infer", "--rest", str(d / "rest.obj"), "--pose", str(d / "pose.obj"),
                 "--unit", "mm", "--out", str(out), "--set", "infer.grid=256"]) == 0
    return out


def test_infer_writes_the_scene_the_json_and_the_figures(inferred):
    names = sorted(p.name for p in inferred.iterdir() if not p.name.startswith("."))
    assert names == ["compression_00.png", "infer.json", "inferred.toml"]
    rec = json.loads((inferred / "infer.json").read_text())
    assert rec["wrinkles"]
    for w in rec["wrinkles"]:
        C = np.asarray(w["control_points_uv"])
        assert C.ndim == 3 and C.shape[1:] == (4, 2)
        assert np.asarray(w["polyline"]).shape[1] == 3
        assert w["depth"] > 0 and w["width"] > 0 and 0 <= w["r"] <= 1 and w["s_full"] > 0
        assert w["pose"].endswith("pose.obj")
    from skinwrinkles.scene import load_scene
    sc = load_scene(inferred / "inferred.toml")
    assert len(sc.field) == 2 and len(sc.large.wrinkles) == sum(
        len(w["control_points_uv"]) for w in rec["wrinkles"])


@pytest.mark.slow
@pytest.mark.parametrize("command", [["fine", "--size", "64", "--quiet"], ["large", "--edits", "0"],
                                     ["render", "--frames", "1", "--size", "64", "--no-video"],
                                     ["export", "--size", "32", "--quiet"]])
def test_the_inferred_scene_runs_through_every_command(inferred, tmp_path, command):
    from skinwrinkles.cli import main
    name, *rest = command
    assert main([name, str(inferred / "inferred.toml"), "--out", str(tmp_path / name), *rest]) == 0


def test_infer_refuses_a_scene_without_animation(tmp_path):
    from skinwrinkles.cli import main
    assert main(["infer", "forehead", "--out", str(tmp_path / "o")]) == 2
    assert main(["infer", "--rest", "x.obj", "--out", str(tmp_path / "o")]) == 2
    assert main(["infer", "--out", str(tmp_path / "o")]) == 2


@pytest.mark.slow
def test_the_viewer_infer_button_fills_the_scene(tmp_path):
    """The viewer's "Infer": the hand's fist fills the fields and wrinkles, editable after."""
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.scene import load_scene
    from skinwrinkles.viewer.model import ViewerModel
    import dataclasses
    hand = load_scene("hand")
    hand = dataclasses.replace(hand, large=dataclasses.replace(hand.large, wrinkles=[]))
    model = ViewerModel(hand, texture_size=32, background=False)
    n_rest = len(load_part("hand").V)            # the whole hand's 1,930 vertices
    assert len(model.V_rest) == n_rest
    n = model.infer(InferOptions(wavelength=3.0, min_length=2.0), frames=12)
    assert len(model.scene.field) == 2 and model.scene.field[0].name.startswith("inferred")
    assert n == len(model.scene.large.wrinkles) > 0
    assert (model.wrinkles is not None) and len(model.V_rest) > n_rest  # refined around them
    model.set_wrinkle(0, depth=0.5)                                     # editable afterwards
    assert model.scene.large.wrinkles[0].depth == 0.5
    model.save_scene(tmp_path / "saved.toml")
    assert len(load_scene(tmp_path / "saved.toml").large.wrinkles) == n
    model.close()


def test_infer_on_a_scene_animation(tmp_path):
    from skinwrinkles.inference.scenes import infer_scene
    from skinwrinkles.scene import scene_from_dict
    sc = scene_from_dict({"part": {"bundled": "hand_dorsal"}, "mapping": {"method": "planar"},
                          "animation": {"kind": "skeleton", "preset": "fist", "frames": 4}})
    new, res, info = infer_scene(sc, InferOptions(grid=96, wavelength=3.0, min_length=2.0))
    assert len(info["times"]) == 4 and res.vertex_compression.shape == (4, info["vertices"])
    assert res.vertex_compression[0].max() < 1e-9            # the first frame is the rest
    assert res.vertex_compression.max() > 0.1
    assert [f.kind for f in new.field] == ["line", "line"]
    assert all(0 <= w.r <= 1 for w in new.large.wrinkles)


def test_infer_refuses_poses_of_another_topology(tmp_path):
    from skinwrinkles.cli import main
    from skinwrinkles.io.meshes import save_mesh
    V, F, _ = grid_mesh(6)
    save_mesh(tmp_path / "rest.obj", V, F)
    W, G, _ = grid_mesh(5)
    save_mesh(tmp_path / "pose.obj", W, G)
    assert main(["infer", "--rest", str(tmp_path / "rest.obj"), "--pose",
                 str(tmp_path / "pose.obj"), "--out", str(tmp_path / "o")]) == 3
    assert main(["infer", "--rest", str(tmp_path / "rest.obj"), "--pose", str(tmp_path / "rest.obj"),
                 "--set", "infer.bogus=1", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_directional_compression_per_direction_and_pose():
    from skinwrinkles.inference.compression import directional_compression
    V, F, UV = grid_mesh(4)
    poses = [V * [0.8, 1, 1], V * [1, 0.7, 1]]          # u squeezed in pose 0, v in pose 1
    G0 = triangle_metrics(V, F, UV)
    Gp = triangle_metrics(np.stack(poses), F, UV)
    ang, c, pose = directional_compression(G0, Gp, bins=4)
    assert np.allclose(ang, [0, 45, 90, 135])
    assert np.allclose(c[:, 0], 0.2) and (pose[:, 0] == 0).all()
    assert np.allclose(c[:, 2], 0.3) and (pose[:, 2] == 1).all()
    # at 45 degrees: 1 - sqrt((0.7^2 + 1) / 2) in pose 1, larger than pose 0's
    assert np.allclose(c[:, 1], 1 - np.sqrt((0.49 + 1) / 2)) and (pose[:, 1] == 1).all()


def test_a_bundled_part_takes_an_atlas():
    """mapping.method = "atlas" on a bundled part: the closed hand_arm split at its charts'
    seams, its weights, targets and groups following the copies, weld giving them back."""
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.session.part_atlas import atlas_part
    part = load_part("hand_arm")
    a = atlas_part(part, 512)
    assert len(a.V) > len(part.V) and len(a.F) == len(part.F)
    assert np.array_equal(a.V, part.V[a.weld])                # every copy is a part vertex
    assert np.array_equal(np.unique(a.weld), np.arange(len(part.V)))
    assert np.array_equal(a.weights, part.weights[a.weld])
    assert a.UV.shape == (len(a.V), 2) and a.UV.min() >= 0 and a.UV.max() <= 1
    for k, g in part.groups.items():
        assert np.array_equal(np.unique(a.weld[a.groups[k]]), np.unique(g))
    # the same triangles of the surface, one UV per corner now
    assert np.array_equal(a.weld[a.F], part.F)


def test_infer_maps_a_closed_bundled_part_with_an_atlas(tmp_path):
    """`skinwrinkles infer hand_arm`: the scene's map folds on the closed part, so it is
    atlased, and the inferred scene keeps mapping.method = "atlas" (and loads)."""
    from skinwrinkles.cli import main
    from skinwrinkles.scene import load_scene
    out = tmp_path / "o"
    assert main(["infer", "hand_arm", "--out", str(out), "--frames", "3",
                 "--set", "infer.grid=128", "--set", "infer.wavelength=3"]) == 0
    rec = json.loads((out / "infer.json").read_text())
    assert rec["mapping"]["method"] == "atlas" and "closed" in rec["mapping"]["why"]
    sc = load_scene(out / "inferred.toml")
    assert sc.part.bundled == "hand_arm" and sc.mapping.method == "atlas"
    assert max(rec["max_compression_per_pose"]) > 0.1



def test_the_fold_is_the_welded_surfaces_across_an_atlas_seam():
    """A sphere split at a seam (its two halves' own vertex copies, as an atlas splits a
    mesh): the mean curvature is the welded sphere's, 1/r, not 0 along the chart rims."""
    import trimesh

    from skinwrinkles.inference.infer import mean_curvature, weld_of
    s = trimesh.creation.icosphere(subdivisions=3, radius=10.0)
    V, F = np.asarray(s.vertices), np.asarray(s.faces, dtype=np.int64)
    east = V[F].mean(axis=1)[:, 0] > 0
    copies = np.unique(F[east])                      # the east half gets its own copies
    new = np.full(len(V), -1)
    new[copies] = len(V) + np.arange(len(copies))
    Vs = np.concatenate([V, V[copies]])
    Fs = F.copy()
    Fs[east] = new[F[east]]
    used = np.unique(Fs)
    assert len(used) > len(V)                        # the seam's vertices are doubled
    H = mean_curvature(Vs, Fs)[used]
    assert np.allclose(H, 0.1, rtol=0.05)
    assert np.allclose(weld_of(Vs)[len(V):], weld_of(Vs)[copies])


@pytest.mark.slow
def test_the_inferred_closed_part_runs_through_every_command(tmp_path):
    """`infer hand_arm`'s scene (bundled part, mapping.method = "atlas") through fine,
    large, render and export."""
    from skinwrinkles.cli import main
    out = tmp_path / "o"
    assert main(["infer", "hand_arm", "--out", str(out), "--frames", "3",
                 "--set", "infer.grid=128", "--set", "infer.wavelength=3"]) == 0
    toml = str(out / "inferred.toml")
    for name, *rest in (["fine", "--size", "32", "--quiet"], ["large", "--edits", "0"],
                        ["render", "--frames", "1", "--size", "32", "--no-video"],
                        ["export", "--size", "32", "--quiet"]):
        assert main([name, toml, "--out", str(tmp_path / name), *rest]) == 0, name


def band_pose(n: int = 11, size: float = 50.0, row: int = 4, squeeze=(0.10, 0.14, 0.10),
              wide_to: float = 15.0):
    """A coarse square (5 mm cells) with a band shortened across (along v): three strips
    of cells (rows ``row`` to ``row + 3``, shortened by ``squeeze``) up to ``x = wide_to``
    mm, only the middle one beyond. In the narrow part every vertex of the band shares
    its fan with the uncompressed strips beside it: the vertex average is about half of
    the triangles' compression."""
    V, F, UV = grid_mesh(n, size)
    h = size / (n - 1)
    k = np.rint(V[:, 1] / h).astype(int)
    wide = V[:, 0] <= wide_to + 1e-9
    below_wide = np.concatenate([[0.0], np.cumsum(squeeze)])[np.clip(k - row, 0, 3)]
    below_narrow = np.where(k > row + 1, squeeze[1], 0.0)
    d = h * np.where(wide, below_wide, below_narrow)     # the shortening below each vertex
    return V, F, UV, V - np.outer(d, [0.0, 1.0, 0.0])


def test_a_curve_goes_on_along_a_narrow_band_that_the_vertex_average_dilutes():
    V, F, UV, pose = band_pose()
    tri_c = compression(V, F, UV, [pose]).compression[0]
    far = UV[F, 0].min(axis=1) > 0.45                    # the narrow part, off the step
    assert abs(tri_c[far].max() - 0.14) < 1e-9
    o = InferOptions(grid=200, wavelength=5.0, min_length=2.0, short_wavelength=0.0)
    res = infer(V, F, UV, [pose], o)
    vc = res.vertex_compression[0]
    band = np.isclose(UV[:, 1], 0.5) | np.isclose(UV[:, 1], 0.6)    # the band's vertices
    assert (vc[band & (V[:, 0] < 10.0)] > o.threshold).all()       # the wide part: seeds
    narrow = band & (V[:, 0] > 25.0) & (V[:, 0] < 45.0)
    assert (vc[narrow] < o.threshold).all() and (vc[narrow] > 0.06).all()   # diluted
    assert 0.5 * o.threshold <= res.grid.continuation(o.threshold) < 0.06
    # the curve seeded in the wide part runs on along the narrow band to its end
    P = max((iw.polyline_uv for iw in res.wrinkles), key=lambda P: P[:, 0].max())
    assert P[:, 0].min() < 0.1 and P[:, 0].max() > 0.9
    on = P[:, 0] > 0.4
    assert ((P[on, 1] > 0.5) & (P[on, 1] < 0.6)).all()
    # without the hysteresis it stops where the band narrows (x = 15 to 20 mm)
    off = infer(V, F, UV, [pose], InferOptions(grid=200, wavelength=5.0, min_length=2.0,
                                               short_wavelength=0.0, hysteresis=False))
    assert off.grid.peak is None and off.wrinkles
    assert max(iw.polyline_uv[:, 0].max() for iw in off.wrinkles) < 0.45

def test_the_continuation_is_the_threshold_scaled_by_the_vertex_averagings_loss():
    from skinwrinkles.inference.tracing import CompressionGrid
    c = np.array([[0.06, 0.09], [0.02, np.nan]])
    peak = np.array([[0.10, 0.10], [0.05, np.nan]])
    g = CompressionGrid(c=c, rest_c=np.zeros((2, 2)), t2=np.zeros((2, 2, 2)),
                        pose=np.zeros((2, 2), int), G=np.zeros((2, 2, 3)),
                        tri=np.zeros((2, 2), int), peak=peak)
    # the texels whose triangles reach 0.08: c / peak = 0.6 and 0.9, median 0.75
    assert g.continuation(0.08) == pytest.approx(0.06)
    g.c = 0.2 * peak                                # clipped at half the threshold
    assert g.continuation(0.08) == pytest.approx(0.04)
    g.c = 2.0 * peak                                # never above it
    assert g.continuation(0.08) == pytest.approx(0.08)
    assert g.continuation(0.5) == 0.5               # no texel reaches it
    g.peak = None
    assert g.continuation(0.08) == 0.08


def test_a_curve_climbs_a_slope_with_no_ridge_in_reach_by_a_quarter_wavelength_at_most():
    """A uniform compression along v (furrows along u) whose priority has a bump at the
    middle and otherwise rises in v: beyond the bump there is no ridge within reach. By
    default a curve moves up the slope by a quarter wavelength (2.5 mm) in all, then
    keeps to the field: a step that always climbed ran it straight at 27 degrees off
    the field, 20 mm up the 100 mm sheet, and where a knuckle's crease ended depended
    on the texel its seed fell in. With ``follow_field`` it stays on the streamline
    through its seed (within a texel, 0.8 mm)."""
    from skinwrinkles.inference.tracing import CompressionGrid, trace_wrinkles
    n = 128
    v = np.repeat((1.0 - (np.arange(n) + 0.5) / n)[:, None], n, axis=1)
    u = v.T[::-1]
    c = np.full((n, n), 0.2)
    t2 = np.zeros((n, n, 2))
    t2[..., 0] = c                                  # the wrinkle direction: u
    G = np.zeros((n, n, 3))
    G[..., 0] = G[..., 2] = 100.0 ** 2              # 100 mm per texture unit
    pr = 0.1 + 0.05 * v + 0.1 * np.exp(-((u - 0.5) ** 2 + (v - 0.5) ** 2) / 0.001)

    def first(follow):
        g = CompressionGrid(c=c, rest_c=np.zeros((n, n)), t2=t2, pose=np.zeros((n, n), int),
                            G=G, tri=np.zeros((n, n), int), priority=pr)
        return trace_wrinkles(g, 0.1, 10.0, 20.0, step_mm=0.5, max_lines=1,
                              follow_field=follow)[0]
    climbs, follows = first(False), first(True)
    for P in (climbs, follows):
        assert abs(P[len(P) // 2, 1] - 0.5) < 0.01 and np.ptp(P[:, 0]) > 0.9
    # 2.5 mm up the slope on each side of the bump's ridge (both halves climb to +v),
    # and no more: the first and last 20 points (10 mm) run along the field
    assert 0.02 < np.ptp(climbs[:, 1]) < 2 * 0.025 + 1.0 / n
    for end in (climbs[:20], climbs[-20:]):
        assert np.ptp(end[:, 1]) < 1e-9
    assert np.ptp(follows[:, 1]) < 1.0 / n
