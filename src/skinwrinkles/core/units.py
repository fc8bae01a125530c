"""The one table of length units: millimetres per unit.

Everything inside skinwrinkles is in millimetres. Mesh files may be in any
unit of :data:`UNIT_TO_MM` (scaled to mm on loading, from mm on saving); an
export is written in one of :data:`EXPORT_UNITS`.
"""

from __future__ import annotations

from skinwrinkles.core.errors import UsageError

__all__ = ["UNIT_TO_MM", "UNITS", "EXPORT_UNITS", "mm_per"]

UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "dm": 100.0, "m": 1000.0, "in": 25.4}
"""Millimetres per unit."""

UNITS = tuple(UNIT_TO_MM)
"""The unit names, in the table's order."""

EXPORT_UNITS = ("m", "cm", "mm")
"""The units an export (glTF, OBJ) may be written in (glTF's own unit is the metre)."""


def mm_per(unit: str, source: str | None = None, place: str = "unit") -> float:
    """Millimetres per ``unit``.

    Parameters
    ----------
    unit : str
        A key of :data:`UNIT_TO_MM`.
    source : str, optional
        The file the unit belongs to (for the error message).
    place : str
        Where the unit was given (for the error message).

    Returns
    -------
    float
        mm per unit: a length in ``unit`` times this is in mm.

    Raises
    ------
    UsageError
        An unknown unit.

    Examples
    --------
    >>> mm_per("in")
    25.4
    """
    if unit not in UNIT_TO_MM:
        raise UsageError(f"unknown unit '{unit}'", file=source, place=place,
                         fix=f"use one of {', '.join(UNITS)}")
    return UNIT_TO_MM[unit]
