"""The texture space as one object: a mesh's UV and whether u wraps, travelling together.

Every function of skinwrinkles that takes ``UV, ..., wrap_u=None`` also takes a
:class:`TextureSpace` in the UV position and then reads its ``wrap_u``: callers
that hold a texture space pass it, not ``ts.uv, wrap_u=ts.wrap_u``. An explicit
``wrap_u`` that contradicts the TextureSpace's is an error. The maps themselves
are made by :mod:`skinwrinkles.texture.space` (which re-exports these names);
this module needs numpy only, so the compiled stages import it cheaply.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skinwrinkles.core.errors import ArgumentError

__all__ = ["TextureSpace", "as_texture_space", "uv_and_wrap"]


@dataclass
class TextureSpace:
    """A mesh's texture-space map: its UV and whether u wraps, travelling together.

    Every function of skinwrinkles that takes ``UV, ..., wrap_u=...`` also
    takes a TextureSpace in the UV position and then reads its ``wrap_u``
    (see :func:`as_texture_space`).

    Parameters
    ----------
    uv : (n, 2) float64 ndarray
        Texture coordinates in texture space [0, 1]^2, v up (also :attr:`UV`).
    wrap_u : bool
        True when u is periodic (cylindrical map): u = 0 and u = 1 are the same line.
    stages : list of (str, (n, 2) ndarray)
        The map after each stage, all in the unit square (the paper's Figure 3 a/b/c).
    report : dict
        :func:`skinwrinkles.texture.space.mapping_report` of the final map plus ``timings_s`` of each stage.

    Examples
    --------
    >>> ts = TextureSpace(np.array([[0.1, 0.2], [0.9, 0.2], [0.5, 0.8]]), wrap_u=True)
    >>> ts.UV is ts.uv, ts.UV.shape
    (True, (3, 2))
    >>> ts.with_UV(np.zeros((5, 2))).wrap_u
    True
    """

    uv: np.ndarray
    wrap_u: bool = False
    stages: list = field(default_factory=list)
    report: dict = field(default_factory=dict)

    @property
    def UV(self) -> np.ndarray:
        """(n, 2) float64 ndarray: the texture coordinates (the API spelling of ``uv``)."""
        return self.uv

    @UV.setter
    def UV(self, value: np.ndarray) -> None:
        self.uv = value

    def with_UV(self, UV: np.ndarray) -> "TextureSpace":
        """The same texture space over other texture coordinates (e.g. a refined mesh's).

        Parameters
        ----------
        UV : (k, 2) float ndarray
            Texture coordinates, texture space [0, 1]^2.

        Returns
        -------
        TextureSpace
            ``UV`` with this space's ``wrap_u`` (no stages, no report: those
            describe the map that was made, not the new coordinates).
        """
        return TextureSpace(uv=UV, wrap_u=bool(self.wrap_u))


def as_texture_space(UV, wrap_u: bool | None = None, name: str = "UV") -> TextureSpace:
    """A :class:`TextureSpace` from either a TextureSpace or an (n, 2) array and ``wrap_u``.

    What every function taking ``UV, ..., wrap_u=None`` calls first.

    Parameters
    ----------
    UV : TextureSpace or (n, 2) float array_like
        A texture space, or texture coordinates in [0, 1]^2 (returned as given,
        not copied).
    wrap_u : bool or None
        With an array: whether u wraps (None = False). With a TextureSpace:
        None, or the space's own value.
    name : str
        The argument's name, for the error message.

    Returns
    -------
    TextureSpace

    Raises
    ------
    ArgumentError
        (a ValueError) if an explicit ``wrap_u`` contradicts the TextureSpace's.

    Examples
    --------
    >>> ts = as_texture_space(np.zeros((3, 2)), wrap_u=True)
    >>> ts.wrap_u, as_texture_space(ts) is ts
    (True, True)
    >>> as_texture_space(ts, wrap_u=False)
    Traceback (most recent call last):
    ...
    skinwrinkles.core.errors.ArgumentError: wrap_u: wrap_u=False contradicts the wrap_u=True of the TextureSpace given as UV (fix: leave wrap_u out: the TextureSpace carries it)
    """
    if isinstance(UV, TextureSpace):
        if wrap_u is not None and bool(wrap_u) != bool(UV.wrap_u):
            raise ArgumentError(f"wrap_u={bool(wrap_u)} contradicts the wrap_u={bool(UV.wrap_u)} "
                                f"of the TextureSpace given as {name}", place="wrap_u",
                                fix="leave wrap_u out: the TextureSpace carries it")
        return UV
    return TextureSpace(uv=UV, wrap_u=bool(wrap_u) if wrap_u is not None else False)


def uv_and_wrap(UV, wrap_u: bool | None = None) -> tuple[np.ndarray, bool]:
    """``(UV array, wrap_u)`` of a TextureSpace or an array (see :func:`as_texture_space`).

    Parameters
    ----------
    UV : TextureSpace or (n, 2) float array_like
    wrap_u : bool or None

    Returns
    -------
    UV : (n, 2) array_like
        The texture coordinates, as given.
    wrap_u : bool
    """
    ts = as_texture_space(UV, wrap_u)
    return ts.uv, bool(ts.wrap_u)
