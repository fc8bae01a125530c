"""Amplitude modulation M(s): the properties the paper's text fixes for Equation 5."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skinwrinkles.dynamics.modulation import modulate_height, modulation


@pytest.mark.parametrize("r", [0.0, 0.1, 0.25, 0.5, 0.9, 1.0])
def test_endpoints(r):
    assert modulation(0.0, r) == pytest.approx(r, abs=1e-15)
    assert modulation(1.0, r) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("r", [0.05, 0.25, 0.5, 0.75])
def test_c1_at_zero(r):
    h = 1e-6
    left = (modulation(0.0, r) - modulation(-h, r)) / h
    right = (modulation(h, r) - modulation(0.0, r)) / h
    assert left == pytest.approx(1 - r, rel=1e-4)
    assert right == pytest.approx(1 - r, rel=1e-9)
    # and continuous
    assert abs(modulation(-1e-12, r) - modulation(1e-12, r)) < 1e-11


def test_zero_r_vanishes_when_stretched():
    s = np.linspace(-5, -1e-9, 50)
    assert np.all(modulation(s, 0.0) == 0.0)
    assert modulation(0.3, 0.0) == pytest.approx(0.3)


def test_r_one_is_constant():
    s = np.linspace(-3, 1, 41)
    np.testing.assert_allclose(modulation(s, 1.0), 1.0, atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(st.floats(-20, 2), st.floats(-20, 2), st.floats(0, 1))
def test_monotone_and_bounded(a, b, r):
    lo, hi = min(a, b), max(a, b)
    m_lo, m_hi = modulation(lo, r), modulation(hi, r)
    assert m_lo <= m_hi + 1e-15
    assert 0.0 <= m_lo <= 1.0 and 0.0 <= m_hi <= 1.0


def test_vectorised_and_broadcast():
    s = np.linspace(-1, 1, 7)
    r = np.array([[0.0], [0.5], [1.0]])
    m = modulation(s, r)
    assert m.shape == (3, 7)
    np.testing.assert_allclose(m[1], [modulation(x, 0.5) for x in s])


def test_clip_above_one():
    assert modulation(3.0, 0.5) == 1.0


def test_bad_r():
    with pytest.raises(ValueError):
        modulation(0.0, 1.5)


def test_modulate_height():
    h = np.array([1.0, 0.5, 0.0])
    np.testing.assert_allclose(modulate_height(h, 0.5), [1.0, 0.75, 0.5])
    np.testing.assert_allclose(modulate_height(h, 1.0), h)
    np.testing.assert_allclose(modulate_height(h, 0.0), 1.0)


def test_infinite_shrinkage_gives_finite_modulation():
    import numpy as np

    from skinwrinkles.dynamics.modulation import modulation
    s = np.array([-np.inf, -1.0, 0.0, 1.0, np.inf])
    for r in (0.0, 0.5, 1.0):
        m = modulation(s, r)
        assert np.isfinite(m).all() and (m >= 0).all() and (m <= 1).all()
    assert np.all(modulation(s, 1.0) == 1.0)


# ------------------------------------------------------------- s_full, the gain (issue 14.3)

S_FULL = st.floats(1e-3, 1.0)
R = st.floats(0.0, 1.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(-20, 2), R)
def test_s_full_one_is_the_paper_reading_exactly(s, r):
    assert modulation(s, r, s_full=1.0) == modulation(s, r)
    a = np.linspace(-3, 1.5, 91)
    np.testing.assert_array_equal(modulation(a, r, 1.0), modulation(a, r))


@settings(max_examples=200, deadline=None)
@given(st.floats(-20, 1), R, S_FULL)
def test_s_full_rescales_s(s, r, s_full):
    # M(s_full * s; s_full) = M(s; 1)
    assert float(modulation(s_full * s, r, s_full)) == pytest.approx(float(modulation(s, r)),
                                                                     rel=1e-12, abs=1e-14)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.01, 0.99), S_FULL)
def test_s_full_keeps_c1_at_zero(r, s_full):
    # M(0) = r and both one-sided slopes (1 - r) / s_full
    h = 1e-7 * s_full
    slope = (1 - r) / s_full
    m0 = float(modulation(0.0, r, s_full))
    assert m0 == r
    right = (float(modulation(h, r, s_full)) - m0) / h
    left = (m0 - float(modulation(-h, r, s_full))) / h
    assert right == pytest.approx(slope, rel=1e-6)
    assert left == pytest.approx(slope, rel=1e-5)


@settings(max_examples=100, deadline=None)
@given(st.floats(-20, 2), st.floats(-20, 2), R, S_FULL)
def test_s_full_monotone_bounded_and_full_at_s_full(a, b, r, s_full):
    lo, hi = sorted((a, b))
    m_lo, m_hi = float(modulation(lo, r, s_full)), float(modulation(hi, r, s_full))
    assert 0.0 <= m_lo <= m_hi <= 1.0
    assert float(modulation(s_full, r, s_full)) == pytest.approx(1.0, abs=1e-15)
    assert float(modulation(min(1.0, s_full * 1.5), r, s_full)) == 1.0


def test_s_full_brings_small_shrinkage_to_full_height():
    # the face's forehead at a brow raise shrinks by about 0.1 across its lines
    assert float(modulation(0.1, 0.0)) == pytest.approx(0.1)
    assert float(modulation(0.1, 0.0, s_full=0.1)) == 1.0
    assert float(modulation(0.08, 0.0, s_full=0.1)) == pytest.approx(0.8)


def test_s_full_broadcasts_and_refuses_bad_values():
    s = np.array([[0.05], [0.1]])
    out = modulation(s, 0.0, np.array([0.1, 0.2]))
    np.testing.assert_allclose(out, [[0.5, 0.25], [1.0, 0.5]])
    for bad in (0.0, -0.5, 1.5, np.nan):
        with pytest.raises(ValueError, match="s_full"):
            modulation(0.1, 0.5, bad)
    with pytest.raises(ValueError, match="s_full"):
        modulation(np.zeros(3), 0.5, np.full(2, 0.5))
