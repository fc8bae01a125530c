"""Parameters with ranges, and their validation from scene tables.

Modules declare their parameters as dataclasses whose fields carry a range and
a one-line description through :func:`param`; :func:`from_mapping` builds such a
dataclass from a TOML table, rejecting unknown keys, wrong types and values out
of range with a :class:`~skinwrinkles.core.errors.SceneError` that names the key.
This keeps the scene format and the modules' own defaults in one place: the
dataclass.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import types
import typing
from typing import Any, Mapping

from skinwrinkles.core.errors import SceneError

__all__ = ["param", "from_mapping", "to_mapping", "describe", "document_fields"]


def param(default: Any, lo: float | None = None, hi: float | None = None,
          doc: str = "", choices: tuple | None = None,
          lo_open: bool = False, hi_open: bool = False) -> Any:
    """A dataclass field with a default, an allowed range and a description.

    Lists and dicts are given as defaults directly; they are copied per instance.

    Parameters
    ----------
    default : object
        The value a missing key takes.
    lo, hi : float, optional
        Allowed range of a number (inclusive unless ``lo_open`` / ``hi_open``).
    doc : str
        One line for the schema document (:func:`describe`).
    choices : tuple, optional
        The allowed values of a string or number.
    lo_open, hi_open : bool
        Exclude the bound itself.

    Returns
    -------
    dataclasses.Field
        The field, its metadata read by :func:`from_mapping` and :func:`describe`.
    """
    meta = {"lo": lo, "hi": hi, "doc": doc, "choices": choices,
            "lo_open": lo_open, "hi_open": hi_open}
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda d=default: _copy(d), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _copy(x: Any) -> Any:
    if isinstance(x, list):
        return [_copy(i) for i in x]
    if isinstance(x, dict):
        return {k: _copy(v) for k, v in x.items()}
    return x


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _check_value(value: Any, tp: Any, where: str, file: str | None) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _check_value(value, a, where, file)
            except SceneError as e:
                errors.append(e)
        raise errors[0]
    if tp is Any:
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"expected a number, got {value!r}", file=file, place=where,
                             fix="write a number such as 0.5")
        if not math.isfinite(value):
            raise SceneError(f"expected a finite number, got {value!r}", file=file,
                             place=where, fix="write a finite number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"expected an integer, got {value!r}", file=file, place=where,
                             fix="write a whole number such as 512")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise SceneError(f"expected true or false, got {value!r}", file=file,
                             place=where, fix="write true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise SceneError(f"expected a string, got {value!r}", file=file, place=where,
                             fix='write a quoted string such as "hand"')
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise SceneError(f"expected a list, got {value!r}", file=file, place=where,
                             fix="write a list such as [1.0, 0.0]")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise SceneError(f"expected {len(args)} items, got {len(value)}", file=file,
                                 place=where, fix=f"write a list of {len(args)} values")
            return tuple(_check_value(v, a, f"{where}[{i}]", file)
                         for i, (v, a) in enumerate(zip(value, args)))
        inner = args[0] if args else Any
        out = [_check_value(v, inner, f"{where}[{i}]", file) for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, Mapping):
            raise SceneError(f"expected a table, got {value!r}", file=file, place=where,
                             fix="write a table of key = value pairs")
        vt = args[1] if len(args) == 2 else Any
        return {str(k): _check_value(v, vt, f"{where}.{k}", file) for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise SceneError(f"expected a table, got {value!r}", file=file, place=where,
                             fix="write a table of key = value pairs")
        return from_mapping(tp, value, where=where, file=file)
    return value


def _check_range(value: Any, meta: Mapping, where: str, file: str | None) -> None:
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise SceneError(f"{value!r} is not one of {', '.join(map(repr, choices))}",
                         file=file, place=where, fix=f"use one of {', '.join(map(str, choices))}")
    lo, hi = meta.get("lo"), meta.get("hi")
    vals = value if isinstance(value, (list, tuple)) else [value]
    for v in vals:
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            continue
        bad_lo = lo is not None and (v <= lo if meta.get("lo_open") else v < lo)
        bad_hi = hi is not None and (v >= hi if meta.get("hi_open") else v > hi)
        if bad_lo or bad_hi:
            lb = "(" if meta.get("lo_open") else "["
            rb = ")" if meta.get("hi_open") else "]"
            rng = f"{lb}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{rb}"
            raise SceneError(f"{v!r} is out of range {rng}", file=file, place=where,
                             fix=f"give a value in {rng}")


def from_mapping(cls: type, table: Mapping[str, Any] | None, where: str = "",
                 file: str | None = None) -> Any:
    """Build dataclass ``cls`` from ``table``, validating every key.

    Parameters
    ----------
    cls : dataclass type
        Its fields' metadata (from :func:`param`) give the ranges.
    table : mapping or None
        Keys and values, as read from TOML. Missing keys take their defaults.
    where : str
        The key path of ``table`` in the file, for messages (``"fine"``).
    file : str, optional
        The file name, for messages.

    Returns
    -------
    cls instance
        With every value checked (and the class's ``validate()`` run, if any).

    Raises
    ------
    SceneError
        On an unknown key, a wrong type or a value out of range.

    Examples
    --------
    >>> from skinwrinkles.core.params import from_mapping
    >>> from skinwrinkles.scene import SceneInfo
    >>> from_mapping(SceneInfo, {"name": "hand", "seed": 3})
    SceneInfo(name='hand', seed=3, description='')
    """
    table = {} if table is None else table
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    prefix = f"{where}." if where else ""
    for key in table:
        if key not in fields:
            import difflib
            close = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f"did you mean '{close[0]}'?" if close else \
                f"known keys: {', '.join(sorted(fields))}"
            raise SceneError(f"unknown key '{key}'", file=file, place=f"{prefix}{key}",
                             fix=f"remove it or correct its spelling ({hint})")
    kwargs = {}
    for name, f in fields.items():
        if name not in table:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise SceneError(f"missing key '{name}'", file=file, place=f"{prefix}{name}",
                                 fix=f"add {name} = ... ({f.metadata.get('doc', '')})")
            continue
        value = _check_value(table[name], hints[name], f"{prefix}{name}", file)
        _check_range(value, f.metadata, f"{prefix}{name}", file)
        kwargs[name] = value
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if callable(check):
        try:
            check()
        except ValueError as e:
            raise SceneError(str(e), file=file, place=where or None,
                             fix="see the scene format in docs/scene.md") from None
    return obj


def to_mapping(obj: Any) -> Any:
    """The inverse of :func:`from_mapping`: a dataclass as plain TOML-ready values.

    Parameters
    ----------
    obj : dataclass instance, list, dict, ndarray or scalar
        What to convert (recursively).

    Returns
    -------
    dict, list or scalar
        Dataclasses become dicts, arrays lists; None values are left out.

    Examples
    --------
    >>> from skinwrinkles.core.params import to_mapping
    >>> from skinwrinkles.scene import SceneInfo
    >>> to_mapping(SceneInfo(name="hand"))
    {'name': 'hand', 'seed': 0, 'description': ''}
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {}
        for f in dataclasses.fields(obj):
            v = to_mapping(getattr(obj, f.name))
            if v is not None:
                out[f.name] = v
        return out
    if isinstance(obj, (list, tuple)):
        return [to_mapping(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_mapping(v) for k, v in obj.items() if v is not None}
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return obj


def describe(cls: type) -> list[tuple[str, str, Any, str]]:
    """The schema rows of a parameter dataclass, for the documentation.

    Parameters
    ----------
    cls : dataclass type
        Fields made with :func:`param`.

    Returns
    -------
    list of (str, str, object, str)
        (key, type name, default, description with its range or choices) per field.

    Examples
    --------
    >>> from skinwrinkles.core.params import describe
    >>> from skinwrinkles.scene import SceneInfo
    >>> describe(SceneInfo)[1]
    ('seed', 'int', 0, 'seed of every random choice. Range [0, 4294967295].')
    """
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        m = f.metadata
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else "required")
        rng = ""
        if m.get("choices"):
            rng = " One of " + ", ".join(map(str, m["choices"])) + "."
        elif m.get("lo") is not None or m.get("hi") is not None:
            rng = f" Range [{m.get('lo', '-inf')}, {m.get('hi', 'inf')}]."
        doc = m.get("doc", "").strip()
        if doc and rng and not doc.endswith("."):
            doc += "."
        rows.append((f.name, _type_name(hints[f.name]), default, (doc + rng).strip()))
    return rows


def document_fields(cls: type) -> type:
    """Class decorator: append a numpydoc ``Parameters`` section made from the fields.

    Each field's type, default, description and range come from its
    :func:`param`, so the docstring cannot drift from the code.

    Parameters
    ----------
    cls : dataclass type
        A dataclass whose fields were made by :func:`param`.

    Returns
    -------
    type
        ``cls``, its ``__doc__`` extended.
    """
    lines = ["", "Parameters", "----------"]
    for key, tp, default, doc in describe(cls):
        lines.append(f"{key} : {tp}, default {default!r}")
        lines.append(f"    {doc}" if doc else "    (no description)")
    cls.__doc__ = inspect.cleandoc(cls.__doc__ or "") + "\n" + "\n".join(lines) + "\n"
    return cls
