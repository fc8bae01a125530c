"""forehead: low-pass filter, ripple depth, generation and the wrinkle fit (Figures 11, 12)."""

import dataclasses

import numpy as np
import pytest

from skinwrinkles.experiments.forehead import (Forehead, ForeheadOptions, fit_wrinkles, forehead_mask,
                                   generate, load_forehead, low_pass, measure, ripple_depth,
                                   ripple_field, seed_wrinkles)
from skinwrinkles.wrinkles.large_scale import LargeOptions, Wrinkle, WrinkleSet


def plane(n=41, size=100.0):
    xs = np.linspace(0, size, n)
    X, Y = np.meshgrid(xs, xs)
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(n * n)], axis=1)
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    F = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    return V, F.astype(np.int64)


@pytest.fixture(scope="module")
def fh():
    return load_forehead()


def test_low_pass_keeps_constants_exactly():
    V, F = plane(11)
    D = np.tile([0.3, -1.0, 2.5], (len(V), 1))
    np.testing.assert_allclose(low_pass(V, F, D, 30.0), D, atol=1e-10)


@pytest.mark.parametrize("wavelength", [10.0, 25.0, 50.0])
def test_low_pass_attenuates_a_ripple_as_documented(wavelength):
    # a ripple along x on a fine plane: scaled by 1 / (1 + (cutoff / lambda)^2) away from the edge
    V, F = plane(81)
    cutoff = 20.0
    z = np.cos(2 * np.pi * V[:, 0] / wavelength)
    out = low_pass(V, F, z[:, None], cutoff)[:, 0]
    mid = (np.abs(V[:, 0] - 50) < 15) & (np.abs(V[:, 1] - 50) < 15)
    gain = np.dot(out[mid], z[mid]) / np.dot(z[mid], z[mid])
    assert gain == pytest.approx(1 / (1 + (cutoff / wavelength) ** 2), rel=0.08)


def test_low_pass_refuses_a_bad_cutoff():
    V, F = plane(5)
    with pytest.raises(ValueError):
        low_pass(V, F, V, 0.0)


def test_ripple_depth_of_a_known_field():
    x = np.linspace(0, 2 * np.pi, 2001)
    d = ripple_depth(0.4 * np.sin(x))
    assert d["max_min"] == pytest.approx(0.8, rel=1e-3)
    assert d["p95_p5"] == pytest.approx(0.8 * np.sin(0.45 * np.pi), rel=0.02)
    assert d["rms"] == pytest.approx(0.4 / np.sqrt(2), rel=0.01)


def test_forehead_data_and_mask(fh):
    assert fh.V.shape == fh.D.shape == fh.Ds.shape
    assert fh.mask.sum() > 300 and (fh.V[fh.mask, 1] >= 66.0).all()
    # the smooth part carries most of the motion, the ripples are small (SPEC: about 1 mm)
    assert np.abs(fh.r[fh.mask]).max() < 2.0
    assert np.linalg.norm(fh.Ds, axis=1).max() > 5.0
    # without any smoothing there is nothing left over
    assert np.abs(ripple_field(fh.V, fh.F, fh.D, fh.D)).max() < 1e-12
    # the mask excludes every boundary vertex
    m = forehead_mask(fh.V, fh.F, -1e9)
    assert 0 < m.sum() < len(fh.V)


def test_generate_without_wrinkles_is_the_smooth_motion(fh):
    Vg, Fg, rest, info = generate(fh, [], LargeOptions())
    np.testing.assert_allclose(Vg, fh.V + fh.Ds)
    m = measure(fh, Vg, Fg, rest)
    assert 0 < m["forehead"]["both"]["mean"] < 0.5


def test_r_zero_wrinkles_vanish_without_motion(fh):
    # Equation 5 with r = 0: no shrinkage, no wrinkle
    still = dataclasses.replace(fh, Ds=np.zeros_like(fh.Ds))
    w = Wrinkle(name="a", control=[[0.3, 0.45], [0.4, 0.45], [0.6, 0.45], [0.7, 0.45]],
                depth=2.0, width=3.0, r=0.0)
    Vg, _, _, _ = generate(still, [w], LargeOptions(), refine=False)
    np.testing.assert_allclose(Vg, fh.V, atol=1e-12)
    # with r = 1 the full depth shows
    Vg, _, _, _ = generate(still, [dataclasses.replace(w, r=1.0)], LargeOptions(), refine=False)
    assert np.abs(Vg - fh.V).max() > 1.0


def test_generate_refines_inside_the_bands(fh):
    w = Wrinkle(name="a", control=[[0.3, 0.45], [0.4, 0.46], [0.6, 0.46], [0.7, 0.45]],
                depth=0.5, width=2.0)
    Vg, Fg, rest, info = generate(fh, [w], LargeOptions(), refine=True)
    assert len(Vg) > len(fh.V) and info["triangles"] == len(Fg)
    np.testing.assert_allclose(rest[:len(fh.V)], fh.V)


def test_fit_recovers_a_planted_wrinkle(fh):
    # a target whose ripples are exactly one known wrinkle: the fit must find it
    true = Wrinkle(name="t", control=[[0.3, 0.44], [0.43, 0.455], [0.57, 0.455], [0.7, 0.44]],
                   depth=0.6, width=3.0)
    h = WrinkleSet(fh.V, fh.F, fh.UV, [true], LargeOptions(), metric=fh.G).displacement()
    synth = dataclasses.replace(fh, r=h)
    seed = seed_wrinkles(synth, 1)
    assert abs(seed[0].control[1][1] - 0.455) < 0.02   # seeded at the trough
    ws, info = fit_wrinkles(synth, 1, LargeOptions(), max_nfev=60)
    assert info["rms_after"] < 0.2 * info["rms_no_wrinkles"]
    w = ws[0]
    assert w.depth == pytest.approx(0.6, rel=0.15)
    assert w.width == pytest.approx(3.0, rel=0.2)
    mid = np.asarray(w.control)[1:3, 1].mean()
    assert mid == pytest.approx(0.455, abs=0.01)


def test_options_are_validated():
    from skinwrinkles.core.errors import SceneError
    from skinwrinkles.core.params import from_mapping
    with pytest.raises(SceneError):
        from_mapping(ForeheadOptions, {"cutoff": -1.0})
    assert from_mapping(ForeheadOptions, {"counts": [2, 3]}).counts == [2, 3]


def test_bundled_scene_holds_the_hand_wrinkles():
    from skinwrinkles.scene import load_scene
    sc = load_scene("forehead")
    assert len(sc.large.wrinkles) >= 3
    assert isinstance(Forehead, type)


@pytest.mark.slow
def test_experiment_command_quick(tmp_path, capsys):
    import json

    from skinwrinkles.cli import main
    assert main(["forehead", "--out", str(tmp_path), "--quick", "--no-refine"]) == 0
    s = json.loads((tmp_path / "forehead.json").read_text())
    d = s["distances"]
    # animating by the smooth motion brings the face far closer than the neutral pose
    assert d["smooth"]["forehead"]["both"]["mean"] < 0.3 * d["neutral"]["forehead"]["both"]["mean"]
    # the fit may not make it worse than no wrinkles at all (it starts near there)
    assert d["fit3"]["fit"]["rms_after"] <= d["fit3"]["fit"]["rms_no_wrinkles"] + 1e-9
    assert (tmp_path / "forehead_fig12b_hand.png").is_file()


def test_command_rejects_bad_flags_before_running(tmp_path):
    from skinwrinkles.cli import main
    assert main(["forehead", "--out", str(tmp_path), "--cutoff", "-3"]) == 2
    assert main(["forehead", "--out", str(tmp_path), "--fit", "2,x"]) == 2
    assert not any(tmp_path.iterdir())
