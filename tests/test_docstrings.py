"""Every public callable of the package has a numpydoc docstring.

The modules are found as in ``tests/test_doctests.py`` (:func:`pkgutil.walk_packages`
over ``skinwrinkles``, ``__main__`` skipped). A module's public callables are the
functions and classes its ``__all__`` names (a module without ``__all__``: the
public functions and classes it defines), the public methods those classes define
themselves (no leading underscore; properties are attributes, not callables), and
in ``commands/*`` always ``add_arguments(parser)`` and ``run(args)``.

Each is read with :class:`numpydoc.docscrape.FunctionDoc` / ``ClassDoc`` and must

- have a docstring;
- if it takes arguments (besides ``self``/``cls``), have a ``Parameters`` section
  naming each of them (``*args``/``**kwargs`` with or without their stars; a
  dataclass's fields may be in ``Parameters`` or ``Attributes``; a class's
  ``__init__`` arguments in the class docstring or in ``__init__``'s own, and
  only where ``__init__`` is defined: a subclass that inherits it, as the
  error classes do, is documented at its base);
- if it returns a value (a return annotation other than ``None``, or a
  ``return <value>`` in its own body), have ``Returns`` (or ``Yields``).

Modules whose docstrings another engineer is writing this round are listed in
``PENDING`` and skipped with the reason; the list empties as they merge.

``python tests/test_docstrings.py`` prints how many callables pass, overall and per
subpackage (``PENDING`` counted too). Measured with it on this branch:

- before (commit 7148cee): 127 of 438 pass;
- after (this branch, PENDING modules as their owners left them): 338 of 439;
  every module outside PENDING passes.

(The issue's "59 of 220" counted the functions only, before the subpackages.)
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import sys
import textwrap
import warnings
from collections import Counter

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import skinwrinkles

#: module -> why it is skipped (docstrings being written by another engineer)
PENDING = {
}
SKIP = {"skinwrinkles.__main__": "importing it runs the command line"}
#: third-party modules whose absence skips a module (a window, a GUI toolkit)
OPTIONAL = ("moderngl_window", "imgui_bundle", "pyglet", "glfw")

MODULES = ["skinwrinkles"] + sorted(
    m.name for m in pkgutil.walk_packages(skinwrinkles.__path__, "skinwrinkles."))


# ----------------------------------------------------------------------------- what is public


def public_callables(module) -> list[tuple[str, object]]:
    """(qualified name, object) of every public function, class and method of ``module``."""
    name = module.__name__
    if hasattr(module, "__all__"):
        names = list(module.__all__)
    else:
        names = [k for k, v in vars(module).items() if not k.startswith("_")
                 and (inspect.isfunction(v) or inspect.isclass(v))
                 and getattr(v, "__module__", None) == name]
    if name.startswith("skinwrinkles.commands."):
        names += [n for n in ("add_arguments", "run") if n not in names and hasattr(module, n)]
    out = []
    for n in names:
        obj = getattr(module, n)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue                                    # constants, tables, modules
        home = sys.modules.get(getattr(obj, "__module__", ""))
        if home is not None and home is not module and home.__name__ in MODULES and \
                obj.__name__ in getattr(home, "__all__", [obj.__name__]):
            continue                                    # a re-export: checked where it lives
        out.append((f"{name}.{n}", obj))
        if inspect.isclass(obj):
            for m, raw in vars(obj).items():
                if m.startswith("_"):
                    continue
                f = raw.__func__ if isinstance(raw, (staticmethod, classmethod)) else raw
                if inspect.isfunction(f):
                    out.append((f"{name}.{n}.{m}", f))
    return out


def arguments(func) -> list[str]:
    """The argument names a docstring must give (stars kept), self/cls left out."""
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    star = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}
    names = [star.get(p.kind, "") + p.name for p in sig.parameters.values()]
    qual = getattr(func, "__qualname__", "")
    if names and names[0] in ("self", "cls") and "." in qual:
        names = names[1:]
    return names


class _Returns(ast.NodeVisitor):
    """Does a function's own body (not a nested one's) return a value or yield?"""

    def __init__(self):
        self.value = self.yields = False
        self.depth = 0

    def visit_FunctionDef(self, node):
        self.depth += 1
        if self.depth == 1:
            self.generic_visit(node)
        self.depth -= 1

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Lambda(self, node):
        pass

    def visit_ClassDef(self, node):
        pass

    def visit_Return(self, node):
        if node.value is not None and not (isinstance(node.value, ast.Constant)
                                           and node.value.value is None):
            self.value = True

    def visit_Yield(self, node):
        self.yields = True

    visit_YieldFrom = visit_Yield


def returns_value(func) -> bool:
    ann = inspect.signature(func).return_annotation
    if ann is not inspect.Signature.empty:
        return ann not in (None, "None", type(None))
    try:
        src = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        return False
    v = _Returns()
    v.visit(ast.parse(src))
    return v.value or v.yields


def documented_names(items) -> set[str]:
    """Names of a numpydoc section (``x, y : float`` gives x and y; stars kept and dropped)."""
    out = set()
    for p in items:
        for n in p.name.split(","):
            n = n.strip()
            if n:
                out |= {n, n.lstrip("*")}
    return out


def problems(qual: str, obj) -> list[str]:
    """What ``obj``'s docstring lacks by the rules above ([] when it passes)."""
    if not (obj.__doc__ or "").strip():
        return [f"{qual}: no docstring"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            doc = (ClassDoc(obj, config={"show_class_members": False}) if inspect.isclass(obj)
                   else FunctionDoc(obj))
        except Exception as e:                     # numpydoc refuses a malformed docstring
            return [f"{qual}: numpydoc cannot read it ({e})"]
    out = []
    if inspect.isclass(obj):
        have = documented_names(doc["Parameters"])
        if dataclasses.is_dataclass(obj):
            have |= documented_names(doc["Attributes"])
        init = obj.__dict__.get("__init__")
        if init is not None and inspect.isfunction(init) and (init.__doc__ or "").strip():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                have |= documented_names(FunctionDoc(init)["Parameters"])
        init = obj.__dict__.get("__init__")              # an inherited one is documented
        needed = arguments(init) if inspect.isfunction(init) else []   # at its class
    else:
        have = documented_names(doc["Parameters"])
        needed = arguments(obj)
        if returns_value(obj) and not (doc["Returns"] or doc["Yields"]):
            out.append(f"{qual}: returns a value but has no Returns section")
    missing = [n for n in needed if n not in have and n.lstrip("*") not in have]
    if missing:
        what = "Parameters lacks" if have else "no Parameters section for"
        out.append(f"{qual}: {what} {', '.join(missing)}")
    return out


def load(name: str):
    try:
        return importlib.import_module(name)
    except ImportError as e:
        if getattr(e, "name", None) and e.name.split(".")[0] in OPTIONAL:
            return None
        raise


# ----------------------------------------------------------------------------- tests


@pytest.mark.parametrize("name", MODULES)
def test_public_callables_have_numpydoc(name):
    if name in SKIP:
        pytest.skip(SKIP[name])
    if name in PENDING:
        pytest.skip(PENDING[name])
    module = load(name)
    if module is None:
        pytest.skip(f"{name} needs an optional GUI package that is not installed")
    found = [p for qual, obj in public_callables(module) for p in problems(qual, obj)]
    assert not found, "\n".join(found)


def test_pending_names_real_modules():
    """A stale PENDING entry (a module renamed or gone) is flagged, not silently kept."""
    assert set(PENDING) <= set(MODULES), sorted(set(PENDING) - set(MODULES))


def test_the_checker_catches_what_it_should():
    """The rules fail on the faults they exist for (an empty check would pass anything)."""
    def bare(x, y=1):
        return x

    def no_returns(x):
        """Do it.

        Parameters
        ----------
        x : float
            Thing.
        """
        return x

    def half(x, *args, **kwargs):
        """Do it.

        Parameters
        ----------
        x, *args : float
            Things.

        Returns
        -------
        float
        """
        return x

    def nothing(x) -> None:
        """Do it.

        Parameters
        ----------
        x : int
            Thing.
        """
        x += 1

    assert problems("bare", bare) == ["bare: no docstring"]
    assert problems("no_returns", no_returns) == ["no_returns: returns a value but has no Returns section"]
    assert problems("half", half) == ["half: Parameters lacks **kwargs"]
    assert problems("nothing", nothing) == []

    @dataclasses.dataclass
    class Half:
        """A table.

        Attributes
        ----------
        a : float
            Documented.
        """
        a: float = 0.0
        b: float = 0.0

    class Sub(Half):
        """The same table, its fields documented at the base."""

    assert problems("Half", Half) == ["Half: Parameters lacks b"]
    assert problems("Sub", Sub) == []


# ----------------------------------------------------------------------------- the count


def count() -> dict[str, Counter]:
    """Subpackage -> Counter(total=..., passing=...) over every module (PENDING too)."""
    table: dict[str, Counter] = {}
    for name in MODULES:
        if name in SKIP:
            continue
        module = load(name)
        if module is None:
            continue
        parts = name.split(".")
        group = parts[1] if len(parts) > 1 else "__init__"
        c = table.setdefault(group, Counter())
        for qual, obj in public_callables(module):
            c["total"] += 1
            c["passing"] += not problems(qual, obj)
    return table


if __name__ == "__main__":
    table = count()
    verbose = "-v" in sys.argv
    print(f"{'subpackage':<14} {'pass':>5} {'of':>5}")
    for g, c in sorted(table.items()):
        print(f"{g:<14} {c['passing']:>5} {c['total']:>5}")
    print(f"{'all':<14} {sum(c['passing'] for c in table.values()):>5} "
          f"{sum(c['total'] for c in table.values()):>5}")
    if verbose:
        for name in MODULES:
            if name in SKIP or (m := load(name)) is None:
                continue
            for qual, obj in public_callables(m):
                for p in problems(qual, obj):
                    print(p)
