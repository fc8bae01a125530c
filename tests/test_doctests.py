"""Every docstring example of the package runs, as a doctest, in CI.

The modules are found with :func:`pkgutil.walk_packages` over ``skinwrinkles``
and their examples with :class:`doctest.DocTestFinder`; ``np`` (numpy) is in
every example's namespace, as in scikit-image. Each module is one test, so a
failure names the module. Examples that need an OpenGL context or a window
are marked ``# doctest: +SKIP`` where they stand.

Skipped modules, each with its reason (the test reports them as skips):
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import numpy as np
import pytest

import skinwrinkles

#: module -> why its doctests do not run here
SKIP = {
    "skinwrinkles.__main__": "importing it runs the command line",
}
#: third-party modules whose absence skips a module (a window, a GUI toolkit)
OPTIONAL = ("moderngl_window", "imgui_bundle", "pyglet", "glfw")

MODULES = ["skinwrinkles"] + sorted(
    m.name for m in pkgutil.walk_packages(skinwrinkles.__path__, "skinwrinkles."))

__doc__ += "".join(f"\n- ``{k}``: {v}" for k, v in SKIP.items()) + "\n"


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    if name in SKIP:
        pytest.skip(SKIP[name])
    try:
        module = importlib.import_module(name)
    except ImportError as e:
        if getattr(e, "name", None) and e.name.split(".")[0] in OPTIONAL:
            pytest.skip(f"needs {e.name}, which is not installed")
        raise
    tests = [t for t in doctest.DocTestFinder().find(module, name, extraglobs={"np": np})
             if t.examples]
    if not tests:
        return
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    report: list[str] = []
    for t in tests:
        runner.run(t, out=report.append)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, "".join(report)


def test_the_examples_of_the_public_api_are_found():
    """The finder sees the examples (an empty run would pass silently)."""
    import skinwrinkles.wrinkles.furrows as furrows
    found = {t.name for t in doctest.DocTestFinder().find(furrows) if t.examples}
    assert "skinwrinkles.wrinkles.furrows.carve_furrows" in found
