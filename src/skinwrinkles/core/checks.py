"""Checks of the arguments at every public entry, each failing with a clear ValueError.

A public function checks its inputs once, at the edge, and the code below it
can trust them (scikit-image's ``check_nD`` habit). Every check raises
:class:`~skinwrinkles.core.errors.ArgumentError` (a :class:`ValueError`) whose
one-line message names the argument, says what is wrong with the value given
and what to give instead::

    F: triangle 0 uses vertex 1000002 but V has 3 vertices (fix: give indices in 0..2)

The checks return the argument converted to what the code below expects
(float64 or int64, C-contiguous), so a caller writes ``V = check_V(V)``.

Examples
--------
>>> import numpy as np
>>> check_V([[0, 0, 0], [1, 0, 0], [0, 1, 0]]).dtype
dtype('float64')
>>> check_number(0, "width", lo=0, lo_open=True)
Traceback (most recent call last):
    ...
skinwrinkles.core.errors.ArgumentError: width: 0 is out of range (0, inf) (fix: give a value in (0, inf))
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Callable, Sequence, TypeVar, cast

import numpy as np

from skinwrinkles.core.errors import ArgumentError

__all__ = ["check_V", "check_F", "check_UV", "check_array", "check_number", "check_values",
           "check_image", "check_choice", "check_fields", "old_keywords"]


def _fail(name: str, problem: str, fix: str) -> ArgumentError:
    return ArgumentError(problem, place=name, fix=fix)


def _shape_text(shape: Sequence[int | str | None]) -> str:
    return "(" + ", ".join("?" if s is None else str(s) for s in shape) + \
        ("," if len(shape) == 1 else "") + ")"


def check_array(x: Any, name: str, shape: Sequence[int | str | None] = (), *,
                dtype: type = np.float64, finite: bool = True, min_rows: int = 0
                ) -> np.ndarray:
    """``x`` as a C-contiguous array of ``dtype`` with the given shape.

    Parameters
    ----------
    x : array_like
        The argument.
    name : str
        Its name, for the message.
    shape : sequence of int, str or None
        The expected shape; ``None`` or a str (a name such as ``"n"``) is any
        length. An empty sequence accepts any shape.
    dtype : numpy type
        ``np.float64`` (numbers) or ``np.int64`` (indices: the values must be
        whole numbers).
    finite : bool
        Refuse NaN and infinity.
    min_rows : int
        The least length of the first axis.

    Returns
    -------
    ndarray
        ``x`` converted, of shape ``shape``.

    Raises
    ------
    ArgumentError
        A value that is not numeric, has the wrong shape, too few rows, NaN or
        infinity, or (for indices) non-whole numbers.

    Examples
    --------
    >>> from skinwrinkles.core.checks import check_array
    >>> check_array([[0, 1, 2]], "F", (None, 3), dtype=np.int64)
    array([[0, 1, 2]])
    """
    try:
        a = np.asarray(x)
        if a.dtype == object or a.dtype.kind not in "biuf":
            raise TypeError
    except (TypeError, ValueError):
        raise _fail(name, f"expected an array of numbers, got {type(x).__name__}",
                    f"give a numpy array of shape {_shape_text(shape)}") from None
    if shape:
        ok = a.ndim == len(shape) and all(
            s is None or isinstance(s, str) or a.shape[i] == s for i, s in enumerate(shape))
        if not ok:
            raise _fail(name, f"expected shape {_shape_text(shape)}, got {a.shape}",
                        f"give an array of shape {_shape_text(shape)}")
    if a.ndim and len(a) < min_rows:
        raise _fail(name, f"has {len(a)} rows, needs at least {min_rows}",
                    "give a non-empty array")
    if a.dtype.kind == "f" and finite and a.size and not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        where = f"[{', '.join(map(str, bad))}]" if a.ndim else ""
        raise _fail(name, f"contains NaN or infinity (first at {name}{where}, "
                          f"{int((~np.isfinite(a)).sum())} such values)",
                    "remove or repair the non-finite values")
    if np.dtype(dtype).kind == "i":
        if a.dtype.kind == "f":
            if a.size and not (np.isfinite(a).all() and (a == np.round(a)).all()):
                raise _fail(name, "contains values that are not whole numbers",
                            "give integer indices")
        if a.size and a.dtype.kind == "u" and a.max() > np.iinfo(np.int64).max:
            raise _fail(name, f"has an index {a.max()} too large for int64",
                        "give indices into the vertex array")
    return np.asarray(a, dtype=dtype, order="C")  # (ascontiguousarray makes 0-d 1-d)


def check_V(V: Any, name: str = "V", dims: Sequence[int] = (3,)) -> np.ndarray:
    """Vertex positions V (n, 3) float64: at least one vertex, all finite.

    Parameters
    ----------
    V : (n, 3) array_like
        Vertex positions (mm).
    name : str
        The argument's name, for the message.
    dims : sequence of int
        The allowed numbers of columns (``(2, 3)`` for points in the plane too).

    Returns
    -------
    (n, d) float64 ndarray

    Examples
    --------
    >>> check_V([[0, 0, 0]]).shape
    (1, 3)
    """
    a = check_array(V, name, (), finite=False)
    if a.ndim != 2 or a.shape[1] not in dims:
        want = " or ".join(f"(n, {d})" for d in dims)
        raise _fail(name, f"expected shape {want}, got {a.shape}",
                    f"give one row of {' or '.join(map(str, dims))} coordinates per vertex")
    return check_array(a, name, (None, a.shape[1]), min_rows=1)


def check_F(F: Any, n_vertices: int, name: str = "F", vertices: str = "V") -> np.ndarray:
    """Triangles F (m, 3) int64: at least one, every index in 0..n_vertices-1.

    Parameters
    ----------
    F : (m, 3) array_like of int
        Vertex indices of each triangle.
    n_vertices : int
        How many vertices the indices refer to.
    name, vertices : str
        The names of F and of its vertex array, for the message.

    Returns
    -------
    (m, 3) int64 ndarray

    Examples
    --------
    >>> check_F([[0, 1, 5]], 3)
    Traceback (most recent call last):
        ...
    skinwrinkles.core.errors.ArgumentError: F: triangle 0 uses vertex 5 but V has 3 vertices (fix: give indices in 0..2)
    """
    a = check_array(F, name, (None, 3), dtype=np.int64, min_rows=1)
    bad = (a < 0) | (a >= n_vertices)
    if bad.any():
        j, k = (int(i) for i in np.argwhere(bad)[0])
        n_bad = int(bad.any(axis=1).sum())
        raise _fail(name, f"triangle {j} uses vertex {int(a[j, k])} but {vertices} has "
                          f"{n_vertices} vertices"
                          + (f" ({n_bad} such triangles)" if n_bad > 1 else ""),
                    f"give indices in 0..{n_vertices - 1}")
    return a


def check_UV(UV: Any, n_vertices: int | None = None, name: str = "UV") -> np.ndarray:
    """Texture coordinates UV (n, 2) float64, finite, one row per vertex.

    Parameters
    ----------
    UV : (n, 2) array_like
        Texture coordinates (u, v), texture space (the unit square, v up).
    n_vertices : int, optional
        The number of rows required (the mesh's vertices).
    name : str
        The argument's name, for the message.

    Returns
    -------
    (n, 2) float64 ndarray
    """
    return check_array(UV, name, (n_vertices, 2), min_rows=1)


def _range_text(lo, hi, lo_open, hi_open) -> str:
    return (f"{'(' if lo_open or lo is None else '['}{'-inf' if lo is None else lo}, "
            f"{'inf' if hi is None else hi}{')' if hi_open or hi is None else ']'}")


def check_number(x: Any, name: str, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, hi_open: bool = False, integer: bool = False
                 ) -> float | int:
    """One finite number in a range.

    Parameters
    ----------
    x : number
        The argument.
    name : str
        Its name, for the message.
    lo, hi : float, optional
        Bounds, inclusive unless ``lo_open`` / ``hi_open``.
    lo_open, hi_open : bool
        Exclude the bound itself (``x > lo`` rather than ``x >= lo``).
    integer : bool
        Require a whole number (returned as int).

    Returns
    -------
    float or int
        ``x`` as a Python number.

    Raises
    ------
    ArgumentError
        ``x`` is not a number, not finite, or out of range.

    Examples
    --------
    >>> from skinwrinkles.core.checks import check_number
    >>> check_number(3, "size", lo=1, integer=True)
    3
    >>> check_number(0.0, "width", lo=0, lo_open=True)
    Traceback (most recent call last):
    ...
    skinwrinkles.core.errors.ArgumentError: ...
    """
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        if isinstance(x, np.ndarray) and x.ndim == 0:
            return check_number(x.item(), name, lo, hi, lo_open=lo_open, hi_open=hi_open,
                                integer=integer)
        raise _fail(name, f"expected {'an integer' if integer else 'a number'}, got {x!r}",
                    "give a single number")
    v = float(x)
    rng = _range_text(lo, hi, lo_open, hi_open)
    if not math.isfinite(v):
        raise _fail(name, f"{x!r} is not a finite number", f"give a value in {rng}")
    if integer and v != round(v):
        raise _fail(name, f"{x!r} is not a whole number", "give an integer")
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
    if bad_lo or bad_hi:
        raise _fail(name, f"{x!r} is out of range {rng}", f"give a value in {rng}")
    return int(round(v)) if integer else v


def check_values(x: Any, name: str, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, hi_open: bool = False, shape=()) -> np.ndarray:
    """A float64 array whose every value is finite and in a range.

    Parameters
    ----------
    x : array_like
        The argument (a number is a 0-d array).
    name : str
        Its name, for the message.
    lo, hi : float, optional
        Bounds, inclusive unless ``lo_open`` / ``hi_open``.
    lo_open, hi_open : bool
        Exclude the bound itself.
    shape : sequence, optional
        The expected shape, as for :func:`check_array`.

    Returns
    -------
    float64 ndarray
        ``x`` converted.

    Examples
    --------
    >>> from skinwrinkles.core.checks import check_values
    >>> check_values([0.5, 1.0], "magnitude", lo=0, hi=1)
    array([0.5, 1. ])
    """
    a = check_array(x, name, shape)
    bad = np.zeros(a.shape, bool)
    if lo is not None:
        bad |= (a <= lo) if lo_open else (a < lo)
    if hi is not None:
        bad |= (a >= hi) if hi_open else (a > hi)
    if bad.any():
        v = a[tuple(np.argwhere(bad)[0])] if a.ndim else a[()]
        rng = _range_text(lo, hi, lo_open, hi_open)
        raise _fail(name, f"value {float(v)!r} is out of range {rng}"
                          + (f" ({int(bad.sum())} such values)" if bad.sum() > 1 else ""),
                    f"give values in {rng}")
    return a


def check_image(img: Any, name: str = "img") -> np.ndarray:
    """An image: (H, W), (H, W, 3) or (H, W, 4) finite float64, at least 1 x 1.

    Parameters
    ----------
    img : array_like
        The argument.
    name : str
        Its name, for the message.

    Returns
    -------
    float64 ndarray
    """
    a = check_array(img, name)
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] in (3, 4))) or 0 in a.shape:
        raise _fail(name, f"expected an image (H, W), (H, W, 3) or (H, W, 4), got {a.shape}",
                    "give a 2-D greyscale or 3-D RGB(A) array")
    return a


def check_choice(x: Any, name: str, choices: Sequence[Any]) -> Any:
    """``x`` if it is one of ``choices``.

    Parameters
    ----------
    x : object
        The argument.
    name : str
        Its name, for the message.
    choices : sequence
        The allowed values.

    Returns
    -------
    object
        ``x``.

    Examples
    --------
    >>> from skinwrinkles.core.checks import check_choice
    >>> check_choice("sum", "combine", ("sum", "min"))
    'sum'
    """
    if x not in choices:
        raise _fail(name, f"{x!r} is not one of {', '.join(map(repr, choices))}",
                    f"use one of {', '.join(map(str, choices))}")
    return x


def check_fields(obj: Any, prefix: str = "") -> Any:
    """Check a parameter dataclass's fields against the ranges of their :func:`param`.

    Parameters
    ----------
    obj : dataclass instance
        Fields made by :func:`skinwrinkles.core.params.param` carry ``lo``,
        ``hi`` and ``choices``; the numbers among them must be finite.
    prefix : str
        Put before each field's name in the message (``"params."``).

    Returns
    -------
    object
        ``obj``.
    """
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        meta = f.metadata
        where = f"{prefix}{f.name}"
        if meta.get("choices") is not None:
            check_choice(v, where, meta["choices"])
        vals = v if isinstance(v, (list, tuple)) else [v]
        for x in vals:
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.number)):
                continue
            check_number(x, where, meta.get("lo"), meta.get("hi"),
                         lo_open=bool(meta.get("lo_open")), hi_open=bool(meta.get("hi_open")))
    return obj


_Fn = TypeVar("_Fn", bound=Callable[..., Any])


def old_keywords(**renamed: str) -> Callable[[_Fn], _Fn]:
    """Decorator: accept a parameter's old keyword name as well as its new one.

    ``@old_keywords(uv="UV")`` lets ``f(uv=...)`` keep working after ``f``'s
    parameter was renamed ``UV`` (the one spelling of the API); positional
    calls are unchanged. Giving both names is an error.

    Parameters
    ----------
    **renamed : str
        Old name = new name.

    Returns
    -------
    callable
        The decorator.

    Examples
    --------
    >>> @old_keywords(uv="UV")
    ... def f(UV):
    ...     return UV
    >>> f(uv=1), f(UV=2), f(3)
    (1, 2, 3)
    """
    def wrap(fn: _Fn) -> _Fn:
        @functools.wraps(fn)
        def inner(*args, **kwargs):
            for old, new in renamed.items():
                if old in kwargs:
                    if new in kwargs:
                        raise TypeError(f"{fn.__name__}() got both '{old}' and '{new}'; "
                                        f"give only '{new}'")
                    kwargs[new] = kwargs.pop(old)
            return fn(*args, **kwargs)
        return cast(_Fn, inner)   # the same signature, as editors and type checkers see it
    return wrap

