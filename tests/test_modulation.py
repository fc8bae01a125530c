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
