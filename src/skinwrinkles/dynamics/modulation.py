"""Amplitude modulation M(s) of wrinkles by skin shrinkage (Section 7, Equation 5).

While a body part moves, every wrinkle's height is scaled by M(s), where s is
the skin's shrinkage perpendicular to the wrinkle (:mod:`skinwrinkles.dynamics.shrinkage`):
wrinkles deepen where the skin shrinks across them and fade where it stretches.

The paper's Equation 5 was lost in the extracted text. The text fixes its
properties: M is C1 at s = 0, M(0) = r (the rest-state height relative to the
maximum), M(1) = 1 (full height when the skin is fully shrunk), M grows with s,
and for r = 0, M(s) = 0 for every s < 0 (the wrinkle appears only when the skin
shrinks). The form used here is a **reconstruction** with all of these
properties, the simplest we know::

    M(s) = r + (1 - r) s              for 0 <= s <= 1
    M(s) = r exp((1 - r) s / r)       for s < 0         (0 when r = 0)

The linear branch reaches 1 at s = 1; the exponential branch has the same value
r and slope 1 - r at s = 0 (hence C1), decays to 0 as the skin stretches and is
never negative. r = 1 gives M = 1 for every s (the paper's finger-joint
wrinkles, r = 1, keep their full height). s above 1 cannot happen by Equation 4
and is clipped to 1.

Per frame, a fine-scale height field h (1 = skin level, smaller = deeper) is
modulated as ``1 - M(s) (1 - h)`` (:func:`modulate_height`), the two modulated
fields are superimposed, and a large-scale wrinkle's displacement is scaled by
M of its own shrinkage.
"""

from __future__ import annotations

import numpy as np

from skinwrinkles.core.checks import check_array, check_values
from skinwrinkles.core.errors import ArgumentError

__all__ = ["modulation", "modulate_height", "R_FINE_DEFAULT"]

#: the paper's default r for fine-scale wrinkles ("usually 0.5")
R_FINE_DEFAULT = 0.5


def modulation(s: np.ndarray | float, r: np.ndarray | float = R_FINE_DEFAULT,
               s_full: np.ndarray | float = 1.0) -> np.ndarray:
    """The amplitude modulation function M(s) (a reconstruction of Equation 5).

    With a gain ``s_full`` (the shrinkage at which the wrinkle reaches its full
    height) M is the same function of ``s / s_full``: M(s; r, s_full) =
    M(s / s_full; r, 1). ``s_full = 1`` is the paper's reading, bit for bit.

    Parameters
    ----------
    s : float or ndarray, any shape
        Shrinkage (Equation 4), dimensionless: 0 at rest, < 0 stretched, up to
        1 shrunk. Values above 1 are clipped to 1; -inf (stretched without
        end) gives 0 for r < 1. NaN is refused.
    r : float or ndarray, broadcastable to ``s``, in [0, 1]
        The rest-state height relative to the maximum height.
    s_full : float or ndarray, broadcastable to ``s``, in (0, 1]
        The shrinkage at which M reaches 1 (default 1, the paper's reading).

    Returns
    -------
    ndarray, the broadcast shape of ``s`` and ``r``
        M(s) in [0, 1], dimensionless.

    Raises
    ------
    ArgumentError
        (a ValueError) for NaN in ``s``, ``r`` outside [0, 1], ``s_full``
        outside (0, 1] or shapes that do not broadcast.

    Examples
    --------
    >>> float(modulation(0.0, 0.5)), float(modulation(1.0, 0.5)), float(modulation(-1.0, 0.0))
    (0.5, 1.0, 0.0)
    >>> float(modulation(0.1, 0.0, s_full=0.2)), float(modulation(0.3, 0.0, s_full=0.2))
    (0.5, 1.0)
    """
    s = check_array(s, "s", finite=False)
    if np.isnan(s).any():
        raise ArgumentError(f"contains NaN ({int(np.isnan(s).sum())} such values)", place="s",
                            fix="give finite shrinkage values (Equation 4)")
    if not (np.ndim(s_full) == 0 and float(s_full) == 1.0):
        s_full = check_values(s_full, "s_full", 0.0, 1.0, lo_open=True)
        try:
            s = s / s_full
        except ValueError:
            raise ArgumentError(f"s {s.shape} and s_full {np.shape(s_full)} do not broadcast "
                                "together", place="s_full",
                                fix="give s_full as a number or in the shape of s") from None
    s = np.minimum(s, 1.0)
    r = check_values(r, "r", 0.0, 1.0)
    try:
        s, r = np.broadcast_arrays(s, r)
    except ValueError:
        raise ArgumentError(f"s {s.shape} and r {r.shape} do not broadcast together",
                            place="r", fix="give r as a number or in the shape of s") from None
    neg = s < 0
    # exponential branch only where s < 0 and r > 0; elsewhere 0 (r = 0) or unused
    safe_r = np.where(r > 0, r, 1.0)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        # tiny r: the exponent is -inf, M -> 0; r = 1: M = 1 for every s, -inf included
        # (where (1 - r) s would be 0 * inf)
        expo = np.where(r > 0, r * np.exp(np.where(neg & (r < 1), (1.0 - r) * s / safe_r, 0.0)),
                        0.0)
        lin = np.where(r < 1, r + (1.0 - r) * s, 1.0)
    return np.where(neg, expo, lin)


def modulate_height(h: np.ndarray, m: np.ndarray | float) -> np.ndarray:
    """A fine height field with its depth scaled by ``m``: ``1 - m (1 - h)``.

    Parameters
    ----------
    h : ndarray
        Height image or per-vertex heights, 1 = skin level, lower = deeper.
    m : array_like, broadcastable to ``h``
        The modulation M(s), e.g. per pixel from an interpolated shrinkage map.

    Returns
    -------
    ndarray, the broadcast shape of ``h`` and ``m``
        The modulated heights (1 where ``m`` = 0).

    Examples
    --------
    >>> float(modulate_height(0.4, 0.5))
    0.7
    """
    h = np.asarray(h, dtype=np.float64)
    return 1.0 - np.asarray(m, dtype=np.float64) * (1.0 - h)
