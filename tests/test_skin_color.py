"""Skin colour of Equation 6: c = b - m a_m - h a_h, clipped."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skinwrinkles.core.errors import SceneError
from skinwrinkles.core.params import from_mapping
from skinwrinkles.render.skin_color import (A_HEMOGLOBIN, A_MELANIN, BASE, PRESETS, SkinColor,
                                     preset, skin_color)

amount = st.floats(0.0, 1.5, allow_nan=False)


def luminance(c):
    return c @ np.array([0.2126, 0.7152, 0.0722])


def test_equation_6_exactly():
    c = skin_color(0.2, 0.1)
    want = np.array(BASE) - 0.2 * np.array(A_MELANIN) - 0.1 * np.array(A_HEMOGLOBIN)
    np.testing.assert_allclose(c, want)
    assert skin_color(0.0, 0.0).tolist() == list(BASE)


@given(amount, amount, st.floats(0.01, 0.5))
@settings(max_examples=60, deadline=None)
def test_more_melanin_is_darker(m, h, dm):
    a, b = skin_color(m, h), skin_color(m + dm, h)
    assert np.all(b <= a)
    assert luminance(b) <= luminance(a)
    if np.all(a > 0) and np.all(b > 0):
        assert luminance(b) < luminance(a)


@given(st.floats(0.0, 0.8), st.floats(0.0, 0.8), st.floats(0.01, 0.4))
@settings(max_examples=60, deadline=None)
def test_more_hemoglobin_is_redder(m, h, dh):
    a, b = skin_color(m, h), skin_color(m, h + dh)
    ra = a[0] / (a[1] + a[2])
    rb = b[0] / (b[1] + b[2])
    assert rb > ra


def test_melanin_absorbs_more_blue_than_red_and_hemoglobin_spares_red():
    assert A_MELANIN[2] > A_MELANIN[1] > A_MELANIN[0]
    assert A_HEMOGLOBIN[0] < A_HEMOGLOBIN[1] and A_HEMOGLOBIN[0] < A_HEMOGLOBIN[2]


@given(st.floats(0, 5), st.floats(0, 5))   # negative amounts are refused (tests/test_api.py)
@settings(max_examples=40, deadline=None)
def test_clipped_to_unit_cube(m, h):
    c = skin_color(m, h)
    assert c.shape == (3,)
    assert np.all((c >= 0) & (c <= 1))


def test_broadcasts_over_arrays():
    m = np.linspace(0, 1, 5)[:, None]
    h = np.linspace(0, 1, 4)[None, :]
    c = skin_color(m, h)
    assert c.shape == (5, 4, 3)
    np.testing.assert_allclose(c[2, 3], skin_color(m[2, 0], h[0, 3]))


def test_presets_go_from_light_to_dark_and_look_like_skin():
    lum = [luminance(preset(n).rgb()) for n in ("light", "medium", "olive", "dark")]
    assert lum == sorted(lum, reverse=True)
    assert lum[0] > 0.7 and lum[-1] < 0.4
    for name in PRESETS:
        c = preset(name).rgb()
        assert c[0] > c[1] > c[2] > 0.05  # skin is red > green > blue, never black


def test_scene_table_validation():
    s = from_mapping(SkinColor, {"melanin": 0.5, "base": [0.9, 0.8, 0.7]}, where="skin")
    assert s.melanin == 0.5 and s.rgb().shape == (3,)
    with pytest.raises(SceneError, match="skin.melanin"):
        from_mapping(SkinColor, {"melanin": 3.0}, where="skin")
    with pytest.raises(SceneError, match="3 values"):
        from_mapping(SkinColor, {"a_m": [0.1, 0.2]}, where="skin")
    with pytest.raises(SceneError, match="unknown key"):
        from_mapping(SkinColor, {"melanine": 0.2}, where="skin")


def test_unknown_preset():
    from skinwrinkles.core.errors import UsageError
    with pytest.raises(UsageError):
        preset("green")
