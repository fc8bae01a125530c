"""Skin colour from the amounts of melanin and hemoglobin (Equation 6).

Bando, Kuratate and Nishita (Section 8) take the plane through the patch of
possible skin colours in RGB space that Tsumura et al. found, spanned by the
amounts of melanin ``m`` and hemoglobin ``h``::

    c = b - m * a_m - h * a_h                                  (Equation 6)

with ``b`` the base colour of skin and ``a_m``, ``a_h`` the light absorption
ratios of the two pigments, "determined empirically". The colour is used as
the ambient and diffuse reflectance of the renderer.

The paper does not print its values; the defaults here were chosen by eye
(see ``tests/test_skin_color.py`` for the properties they keep):

- ``b`` = (0.98, 0.90, 0.84): skin with no pigment, a pale warm white.
- ``a_m`` = (0.60, 0.64, 0.68): melanin absorbs across the whole visible range,
  a little more towards blue, so more melanin gives a darker, browner skin
  without turning it orange (at m = 0.9 the colour is about (0.43, 0.26, 0.18)).
- ``a_h`` = (0.02, 0.22, 0.17): oxygenated hemoglobin absorbs green (its
  542/577 nm bands) and blue and hardly red, so more hemoglobin gives a redder,
  ruddier skin.

:data:`PRESETS` gives light to dark skin tones in the manner of the paper's
Figure 16.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skinwrinkles.core.checks import check_values
from skinwrinkles.core.errors import ArgumentError, UsageError
from skinwrinkles.core.params import document_fields, param

__all__ = ["SkinColor", "skin_color", "PRESETS", "preset", "BASE", "A_MELANIN",
           "A_HEMOGLOBIN", "material_kind", "MATERIAL_KINDS", "MATERIAL_ALBEDO"]

BASE = (0.98, 0.90, 0.84)
A_MELANIN = (0.60, 0.64, 0.68)
A_HEMOGLOBIN = (0.02, 0.22, 0.17)


def skin_color(melanin: float | np.ndarray, hemoglobin: float | np.ndarray,
               base=BASE, a_m=A_MELANIN, a_h=A_HEMOGLOBIN) -> np.ndarray:
    """Equation 6: ``c = b - m a_m - h a_h``, clipped to [0, 1].

    Parameters
    ----------
    melanin, hemoglobin : float or ndarray (...)
        Amounts m and h of the two pigments, dimensionless, >= 0 (0 = none,
        about 1 = dark or very red skin; more only darkens towards black);
        arrays broadcast together.
    base : (3,) array_like
        Base colour b of skin without pigment, RGB in [0, 1].
    a_m, a_h : (3,) array_like
        Light absorption ratios of melanin and hemoglobin, RGB, >= 0.

    Returns
    -------
    (..., 3) float64 ndarray
        The skin colour in linear RGB, each channel in [0, 1]; (3,) for scalars.

    Raises
    ------
    ArgumentError
        (a ValueError) for NaN or infinity, negative amounts or colours that
        are not 3 values in range.

    Examples
    --------
    >>> skin_color(0.0, 0.0)
    array([0.98, 0.9 , 0.84])
    >>> skin_color([0.1, 0.9], 0.3).shape
    (2, 3)
    """
    m = check_values(melanin, "melanin", 0.0)[..., None]
    h = check_values(hemoglobin, "hemoglobin", 0.0)[..., None]
    b = check_values(base, "base", 0.0, 1.0, shape=(3,))
    am = check_values(a_m, "a_m", 0.0, shape=(3,))
    ah = check_values(a_h, "a_h", 0.0, shape=(3,))
    try:
        np.broadcast_shapes(m.shape, h.shape)
    except ValueError:
        raise ArgumentError(f"melanin {m.shape[:-1]} and hemoglobin {h.shape[:-1]} do not "
                            "broadcast together", place="hemoglobin",
                            fix="give arrays of the same shape, or a number") from None
    c = b - m * am - h * ah
    return np.clip(c, 0.0, 1.0)


@document_fields
@dataclass
class SkinColor:
    """The ``[skin]`` table: pigment amounts and the constants of Equation 6."""

    melanin: float = param(0.15, lo=0.0, hi=1.5, doc="amount of melanin m (0 pale, 1 dark)")
    hemoglobin: float = param(0.30, lo=0.0, hi=1.5, doc="amount of hemoglobin h (redness)")
    base: list[float] = param(list(BASE), lo=0.0, hi=1.0,
                              doc="base colour b of skin without pigment (RGB)")
    a_m: list[float] = param(list(A_MELANIN), lo=0.0, hi=2.0,
                             doc="light absorption ratio of melanin a_m (RGB)")
    a_h: list[float] = param(list(A_HEMOGLOBIN), lo=0.0, hi=2.0,
                             doc="light absorption ratio of hemoglobin a_h (RGB)")

    def validate(self) -> None:
        """Check the values together (what a range per field cannot say).

        Raises
        ------
        ValueError
            Naming the first bad field and what it must be.
        """
        for name in ("base", "a_m", "a_h"):
            if len(getattr(self, name)) != 3:
                raise ValueError(f"skin.{name} must have 3 values (red, green, blue)")

    def rgb(self) -> np.ndarray:
        """The colour of Equation 6.

        Returns
        -------
        (3,) float64 ndarray
            Linear RGB, each channel in [0, 1].
        """
        return skin_color(self.melanin, self.hemoglobin, self.base, self.a_m, self.a_h)


# name -> (melanin, hemoglobin): light to dark tones as in Figure 16
PRESETS: dict[str, tuple[float, float]] = {
    "light": (0.10, 0.30),
    "medium": (0.35, 0.30),
    "olive": (0.55, 0.22),
    "dark": (0.90, 0.30),
}


def preset(name: str) -> SkinColor:
    """A :class:`SkinColor` for one of :data:`PRESETS`.

    Parameters
    ----------
    name : {'light', 'medium', 'olive', 'dark'}
        The skin tone (Figure 16).

    Returns
    -------
    SkinColor
        Its melanin and hemoglobin amounts, the default constants.

    Examples
    --------
    >>> preset("dark").melanin
    0.9
    """
    if name not in PRESETS:
        raise UsageError(f"unknown skin preset '{name}'",
                         fix=f"use one of {', '.join(PRESETS)}")
    m, h = PRESETS[name]
    return SkinColor(melanin=m, hemoglobin=h)


#: What a carried (unselected, unwrinkled) part is drawn as, by kind: its index is the
#: kind :func:`material_kind` gives and the fragment shader's palette (``skin.frag.glsl``,
#: linear reflectance). Kind 0 keeps the skin colour of Equation 6 (the back of the head).
MATERIAL_KINDS = ("skin", "sclera", "iris", "teeth", "gums", "lashes")

#: The linear reflectance each kind of :data:`MATERIAL_KINDS` is drawn with, in its
#: order (``albedo_of`` in ``skin.frag.glsl`` holds the same numbers, which
#: ``tests/test_export.py`` checks); None for skin, which keeps Equation 6. Exports
#: give the carried parts' materials these colours.
MATERIAL_ALBEDO = (None, (0.78, 0.74, 0.70), (0.16, 0.10, 0.06), (0.80, 0.76, 0.64),
                   (0.55, 0.20, 0.20), (0.04, 0.03, 0.025))

#: Words in a material's name and the kind they make (first match wins); "hidden" parts
#: are see-through layers of a production head (eye occlusion, tear film, eye blend
#: shells) that would otherwise cover the eyes with an opaque skin-coloured shell, and
#: eyelash and eyebrow cards (hair drawn as opaque cards reads as a black band).
_KIND_WORDS = (("occlusion", "hidden"), ("lacrimal", "hidden"), ("tear", "hidden"),
               ("eyeblend", "hidden"), ("cornea", "hidden"), ("sclera", "sclera"),
               ("iris", "iris"), ("pupil", "iris"), ("teeth", "teeth"), ("tooth", "teeth"),
               ("gum", "gums"), ("tongue", "gums"), ("mouth", "gums"), ("lash", "hidden"),
               ("brow", "hidden"), ("hair", "lashes"))


def material_kind(name: str) -> int:
    """The kind a carried part is drawn as, from its material's name.

    Parameters
    ----------
    name : str
        A material name, with or without its ``material:`` prefix (case ignored).

    Returns
    -------
    int
        An index into :data:`MATERIAL_KINDS` (0, skin, when no word matches), or
        -1 for a see-through layer that is not drawn.

    Examples
    --------
    >>> material_kind("material:M_ScleraLeft"), material_kind("M_Teeth"), material_kind("M_BackHead")
    (1, 3, 0)
    >>> material_kind("M_EyeOcclusion")
    -1
    """
    low = str(name).lower().replace("material:", "").replace("_", "")
    for word, kind in _KIND_WORDS:
        if word in low:
            return -1 if kind == "hidden" else MATERIAL_KINDS.index(kind)
    return 0
