"""Wrinkles from motion at two wavelengths, the extension preset, and the view figures."""

from __future__ import annotations

import numpy as np
import pytest

from skinwrinkles.inference.infer import InferOptions, infer


def strip_mesh(nx: int = 81, ny: int = 21, sx: float = 80.0, sy: float = 20.0):
    x, y = np.meshgrid(np.linspace(0, sx, nx), np.linspace(0, sy, ny))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(nx * ny)], 1)
    i = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    F = np.concatenate([np.stack([i, i + 1, i + nx + 1], 1), np.stack([i, i + nx + 1, i + nx], 1)])
    UV = np.stack([x.ravel() / sx, 0.25 + 0.5 * y.ravel() / sy], 1)
    return V, F.astype(np.int64), UV


def squeezed(V: np.ndarray) -> np.ndarray:
    """Shortened by 20 % along y over x < 45 mm, and over a 12 mm patch at 58 to 70 mm."""
    x = V[:, 0]

    def win(a, b, e=1.5):
        return np.clip((x - a) / e, 0, 1) * np.clip((b - x) / e, 0, 1)
    w = np.maximum(win(-10.0, 45.0), win(58.0, 70.0))
    P = V.copy()
    P[:, 1] = V[:, 1] * (1.0 - 0.2 * w)
    return P


def test_the_short_wavelength_fills_a_patch_too_short_for_the_long_one():
    V, F, UV = strip_mesh()
    P = squeezed(V)
    base = dict(grid=256, wavelength=10.0, min_length=2.0, fold=False)
    one = infer(V, F, UV, [P], InferOptions(short_wavelength=0.0, **base))
    two = infer(V, F, UV, [P], InferOptions(short_wavelength=4.0, **base))

    def in_patch(res):
        return [w for w in res.wrinkles if 56.0 < np.median(w.polyline[:, 0]) < 72.0]
    # the long pass: only the 55 mm region (the patch is shorter than 2 x 10 mm)
    assert one.wrinkles and not in_patch(one)
    assert all(np.median(w.polyline[:, 0]) < 50.0 for w in one.wrinkles)
    # the short pass adds wrinkles in the patch, along x (across the squeeze), at least 8 mm
    # long, and none within half a long wavelength of the long ones
    short = in_patch(two)
    assert short
    for w in short:
        Q = w.polyline
        assert np.ptp(Q[:, 0]) > 7.0 > np.ptp(Q[:, 1])
        for L in one.wrinkles:
            d = np.min(np.linalg.norm(Q[:, None] - L.polyline[None], axis=2))
            assert d >= 0.5 * 10.0 - 1.0
    # the long pass is left as it was
    assert len(two.wrinkles) > len(one.wrinkles)
    for a, b in zip(one.wrinkles, two.wrinkles):
        np.testing.assert_allclose(a.polyline_uv, b.polyline_uv)


def test_a_short_wavelength_not_below_the_long_one_adds_nothing():
    V, F, UV = strip_mesh()
    P = squeezed(V)
    base = dict(grid=256, wavelength=4.0, min_length=2.0, fold=False)
    a = infer(V, F, UV, [P], InferOptions(short_wavelength=0.0, **base))
    b = infer(V, F, UV, [P], InferOptions(short_wavelength=4.0, **base))
    assert len(a.wrinkles) == len(b.wrinkles)


def test_the_extend_preset_bends_the_fingers_back_and_spreads_them():
    from skinwrinkles.motion.animation import (EXTEND_DEG, PRESETS, SPREAD_DEG, AnimationSpec,
                                               keyframes_of)
    assert "extend" in PRESETS["skeleton"]
    bones = ["finger2-1.L", "finger2-2.L", "finger2-3.L", "finger5-1.R", "wrist.L"]
    spec = AnimationSpec(kind="skeleton", preset="extend", duration=2.0)
    spec.validate()
    keys = keyframes_of(spec, bones=bones)
    assert [k.time for k in keys] == [0.0, 1.0, 2.0]
    rot = keys[1].rotations
    assert set(rot) == {"finger2-1.L", "finger2-2.L", "finger2-3.L", "finger5-1.R"}
    assert rot["finger2-1.L"] == [EXTEND_DEG[0], 0.0, SPREAD_DEG[2]]
    assert rot["finger2-2.L"] == [EXTEND_DEG[1], 0.0, 0.0]
    assert rot["finger5-1.R"] == [EXTEND_DEG[0], 0.0, -SPREAD_DEG[5]]     # mirrored
    assert all(r[0] < 0 for r in rot.values())


@pytest.mark.slow
def test_the_extension_compresses_the_back_of_the_knuckles_and_the_fist_the_palm():
    """On the whole hand (hand_arm): extension shortens the skin over the back of the
    middle finger's knuckle (MCP), the fist the palm side of it."""
    from skinwrinkles.inference.compression import compression
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.motion.animation import AnimationSpec, rig_of, sample
    part = load_part("hand_arm")
    V, F = part.V, part.F
    names = list(part.bone_names)
    i = names.index("finger3-1.L")
    head = np.asarray(part.bone_heads[i], float)
    # the back of the hand: the vertices the (dorsal) bundled hand shares
    from scipy.spatial import cKDTree
    on_back = cKDTree(load_part("hand_dorsal").V).query(V)[0] < 1e-6
    cen = V[F].mean(axis=1)
    near = np.linalg.norm(cen - head, axis=1) < 15.0
    tri_d = near & on_back[F].all(axis=1)
    back = (cen[tri_d] - head).mean(axis=0)
    tri_p = near & ~on_back[F].any(axis=1) & ((cen - head) @ back < 0)
    assert tri_d.sum() >= 3 and tri_p.sum() >= 3
    UV = V[:, :2]     # any map: the stretches do not depend on it (non-degenerate triangles)
    e1, e2 = UV[F[:, 1]] - UV[F[:, 0]], UV[F[:, 2]] - UV[F[:, 0]]
    ok = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) > 1e-6
    out = {}
    for preset in ("extend", "fist"):
        spec = AnimationSpec(kind="skeleton", preset=preset, duration=2.0)
        rig = rig_of(spec, part, V)
        P = rig(sample(rig.keyframes(spec), 1.0, "smoothstep"))
        c = compression(V, F, UV, [P]).compression[0]
        out[preset] = (float(np.median(c[tri_d & ok])), float(np.median(c[tri_p & ok])))
    # medians over the triangles of each side (a few collapse under linear blend skinning)
    assert out["extend"][0] > 0.15 > 0.05 > out["extend"][1]
    assert out["fist"][1] > 0.3 > 0.1 > out["fist"][0]


def test_the_figure_draws_a_view_of_the_rest_surface(tmp_path):
    from skinwrinkles.inference.figures import compression_figure
    V, F, UV = strip_mesh(41, 11)
    P = squeezed(V)
    res = infer(V, F, UV, [P], InferOptions(grid=128, wavelength=10.0, min_length=1.0))
    assert res.wrinkles
    out = compression_figure(tmp_path / "v.png", UV, F, res.vertex_compression[0],
                             res.vertex_direction[0], res.wrinkles, "view", V=V)
    import png
    with open(out, "rb") as fh:
        w, h, rows, _ = png.Reader(file=fh).asRGBA8()
        img = np.array([list(r) for r in rows], dtype=np.uint8).reshape(h, w, 4)
    green = (img[..., 1] > 200) & (img[..., 0] < 100) & (img[..., 2] < 100)
    assert green.sum() > 50          # the wrinkles' polylines are drawn (lime)
    # a view from behind: every triangle faces away
    with pytest.raises(ValueError, match="faces the view"):
        compression_figure(tmp_path / "b.png", UV, F, res.vertex_compression[0],
                           res.vertex_direction[0], [], "behind", V=V,
                           axes=[[1, 0, 0], [0, -1, 0]])


def _tool(name: str):
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_inferred_knuckle_wrinkles_lie_within_3_mm_of_the_hand_placed_ones():
    """Issue 15's hand criterion, from the relaxed hand to the extension: at every finger
    joint the motion compresses, an inferred wrinkle within 3 mm of a hand-placed one."""
    h = _tool("validate_infer").hand_check(only=("extend_from_relaxed",))
    x = h["extend_from_relaxed"]
    assert x["compressed_joints"] >= 12
    assert x["compressed_joints_within_3mm"] == x["compressed_joints"]
    # across the fingers, and where the posed skin folds inward more than on average
    assert np.median([w["angle_to_bone_deg"] for w in x["wrinkles"]]) > 60.0
    assert x["mean_fold_along_per_mm"] > x["mean_fold_compressed_per_mm"] > 0


@pytest.mark.slow
def test_the_fist_creases_lie_within_3_mm_of_the_hand_placed_ones():
    """Issue 15's hand criterion for the fist (the hand part in its own two charts): at every
    finger joint whose hand-placed furrows the fist shortens across, an inferred crease
    within 3 mm of one; the one joint it compresses only along them (the little finger's
    knuckle, its furrows on the back, which the fist stretches) has none."""
    h = _tool("validate_infer").hand_check(only=("fist",))
    x = h["fist"]
    assert x["compressed_across_joints"] >= 12
    assert x["compressed_across_joints_within_3mm"] == x["compressed_across_joints"]
    assert x["compresses_joints"] == x["compressed_across_joints"]     # a wavelength or more
    assert x["compresses_joints_alongside_3mm"] == x["compresses_joints"]
    assert x["compressed_joints_within_3mm"] >= x["compressed_joints"] - 1
    for jn, v in x["joints"].items():
        if v["compressed"] and not v["compressed_across"]:
            assert v["compression_across"] < 0.01


@pytest.mark.slow
def test_the_spread_creases_lie_within_3_mm_of_the_hand_placed_ones():
    """Issue 15's hand criterion for the spread. It shortens across a wavelength or more
    of one joint's furrows: the index knuckle's palm crease, along which an inferred
    crease lies within 3 mm (and goes on past the furrow's end around the finger's
    side, where the skin is compressed as much). The ring knuckle's back furrows it
    shortens across on a triangle or two at their end only (the rim of the compressed
    patch at the finger's side, 3 to 10 mm from them): no crease belongs there."""
    h = _tool("validate_infer").hand_check(only=("spread",))
    J = h["spread"]["joints"]
    assert {j for j, v in J.items() if v["compressed_across"]} == {"finger2-1.L", "finger4-1.L"}
    assert {j for j, v in J.items() if v["compresses"]} == {"finger2-1.L"}
    assert J["finger4-1.L"]["compressed_across_mm"] < 3.0 <= J["finger2-1.L"]["compressed_across_mm"]
    v = J["finger2-1.L"]
    assert v["alongside_mm"] <= 3.0 and v["alongside_length_mm"] >= 2.0
    assert v["alongside_angle_deg"] <= 30.0


@pytest.mark.slow
def test_the_hand_criterion_holds_at_other_grids_and_in_the_atlas():
    """The fist's 12 joints and the spread's index knuckle within 3 mm at 768 and 1536
    texels and in hand_arm's atlas, not only at the check's 1024: before the climb was
    bounded a step with no ridge in reach ran up the slope at 27 degrees off the field,
    and the fist's ring knuckle came out 3.65 mm at 768 and 4.45 mm in the atlas."""
    r = _tool("validate_infer").hand_robustness(grids=(768, 1536))
    for case, x in r.items():
        fist = [v for v in x["fist"].values() if v["compresses"]]
        assert len(fist) == 12, case
        assert all(v["whole"] <= 3.0 and v["alongside"] <= 3.0 for v in fist), case
        spread = {j: v for j, v in x["spread"].items() if v["compresses"]}
        assert list(spread) == ["finger2-1"] and spread["finger2-1"]["alongside"] <= 3.0, case


@pytest.mark.slow
def test_the_brows_meet_the_issue_criteria(tmp_path):
    """The smooth brow raise (30 mm cut-off): wrinkles in the scan's troughs (mean ripple
    below -0.1 mm) that bring the motion nearer the scan than the hand-placed ones do."""
    import json
    out = tmp_path / "v.json"
    assert _tool("validate_infer").main(["--only", "brow_raise", "frown", "--json",
                                         str(out)]) == 0
    rows = {r["expression"]: r for r in json.loads(out.read_text())}
    b = rows["brow_raise"]
    assert len(b["wrinkles"]) >= 4 and b["mean_ripple_along_mm"] < -0.1
    assert b["distance_inferred_mm"] < b["distance_hand_mm"] < b["distance_smooth_mm"]
    f = rows["frown"]
    assert f["mean_ripple_along_mm"] < -0.1
    # the frown's wrinkles leave the distance where the smooth motion has it: its ripples
    # are small, and which of its wrinkles are traced moves the distance by about 1 %
    assert f["distance_inferred_mm"] <= 1.01 * f["distance_smooth_mm"]


_KIT = __import__("pathlib").Path(__file__).resolve().parents[2] / "shared" / "data" / "ict-facekit"


@pytest.mark.slow
@pytest.mark.skipif(not (_KIT / "expressions.npz").is_file(), reason="needs the ICT-FaceKit")
def test_the_smile_meets_the_issue_criteria():
    """The scenes' smile preset on the kit's whole face: along the inferred wrinkles the
    filtered-away ripple is a trough, and they bring the smooth motion nearer the scan;
    short wrinkles lie at the outer eye corners (where crow's feet belong)."""
    rows = _tool("validate_infer").face_check(str(_KIT), names=["smile"])
    r = rows[0]
    assert r["mean_ripple_along_mm"] < -0.1
    assert r["distance_inferred_mm"] < r["distance_smooth_mm"]
    assert r["wrinkles"] >= 6
    mids = np.asarray(r["midpoints_mm"])             # the kit's face: x across, y up, mm
    corner = (np.abs(mids[:, 0]) > 40.0) & (mids[:, 1] > 20.0) & (mids[:, 1] < 45.0)
    assert (mids[corner, 0] > 0).any() and (mids[corner, 0] < 0).any()


def test_a_wrinkle_goes_on_across_a_chart_seam():
    """A strip in two charts (split at x = 40 mm, the right one moved 0.1 along u, as an
    atlas places them): squeezed across its length, its wrinkles run on from one chart
    into the other, one Bezier set per chart, the curve continuous on the surface."""
    V, F, _ = strip_mesh()
    x = V[:, 0]
    right = V[F].mean(axis=1)[:, 0] > 40.0
    ids = np.unique(F[right])
    new = np.full(len(V), -1)
    new[ids] = len(V) + np.arange(len(ids))
    Vs = np.concatenate([V, V[ids]])
    Fs = F.copy()
    Fs[right] = new[F[right]]
    u = np.concatenate([0.9 * x / 80.0, 0.55 + 0.9 * (x[ids] - 40.0) / 80.0])
    v = np.concatenate([0.25 + 0.5 * V[:, 1] / 20.0, 0.25 + 0.5 * V[ids, 1] / 20.0])
    UV = np.stack([u, v], 1)
    P = Vs * [1.0, 0.8, 1.0]
    res = infer(Vs, Fs, UV, [P], InferOptions(grid=256, wavelength=10.0, min_length=2.0,
                                              fold=False, short_wavelength=0.0))
    assert res.wrinkles
    for iw in res.wrinkles:
        X = iw.polyline
        assert np.ptp(X[:, 0]) > 70.0                      # nearly the strip's 80 mm
        assert np.linalg.norm(np.diff(X, axis=0), axis=1).max() < 2.0   # no jump in 3D
        C = iw.control_points_uv
        assert (C[..., 0] < 0.45 + 1e-6).all(axis=1).any() and (C[..., 0] > 0.55 - 1e-6).all(
            axis=1).any()                                  # pieces in each chart, none across
        assert not ((C[..., 0] < 0.45).any(axis=1) & (C[..., 0] > 0.55).any(axis=1)).any()
