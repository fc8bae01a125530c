"""The package's import graph: arrows run one way along the data flow.

Read from the source with :mod:`ast` (imports inside functions count too):
no cycle between modules, none between subpackages, the subpackages in the
order the data flows, ``gallery`` never importing ``commands``, the front ends
(viewer, commands, gallery) building scenes only through ``session``, and no
private name (``_x``) imported from another module.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "src" / "skinwrinkles"
PKG = "skinwrinkles"

# the data flow, lowest first: a subpackage may import only those before it
LAYERS = ["core", "mesh", "io", "texture", "fields", "wrinkles", "motion", "dynamics",
          "render", "scene", "session", "inference", "export", "experiments", "viewer", "gallery",
          "commands", "cli", "__main__"]
# modules that build a scene's stages; front ends reach them only through session
BUILDERS = {"session.stages", "wrinkles.refinement", "dynamics.frame", "viewer.worker"}
FRONT_ENDS = {"viewer", "commands", "gallery"}


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    out = {}
    for p in sorted(root.rglob("*.py")):
        parts = [PKG, *p.relative_to(root).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def import_graph(files: dict[str, Path]) -> tuple[dict[str, set[str]], list[tuple[str, str, str]]]:
    """(edges module -> imported modules of the package, private imports (who, from, name))."""
    edges: dict[str, set[str]] = defaultdict(set)
    private = []
    for mod, path in files.items():
        base = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                for a in node.names:
                    name = a.name
                    while name and name not in files:  # import a.b.c imports a.b.c
                        name = name.rpartition(".")[0]
                    if name and name != mod:
                        edges[mod].add(name)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    b = base[:len(base) - node.level + 1]
                    src = ".".join(b + ([node.module] if node.module else []))
                else:
                    src = node.module or ""
                if not src.startswith(PKG):
                    continue
                for a in node.names:
                    sub = f"{src}.{a.name}"
                    if sub in files:        # from pkg import module
                        target = sub
                    else:
                        target = src
                        if a.name.startswith("_") and not a.name.startswith("__"):
                            private.append((mod, src, a.name))
                    if target in files and target != mod:
                        edges[mod].add(target)
    return edges, private


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as a list of nodes (first == last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(edges.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(edges):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def subpackage(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "(package)"


def package_edges(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = defaultdict(set)
    for a, bs in edges.items():
        for b in bs:
            pa, pb = subpackage(a), subpackage(b)
            if pa != pb and "(package)" not in (pa, pb):
                out[pa].add(pb)
    return out


@pytest.fixture(scope="module")
def graph():
    files = module_files()
    edges, private = import_graph(files)
    return files, edges, private


def test_no_module_cycle(graph):
    _, edges, _ = graph
    cycle = find_cycle(edges)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_subpackage_cycle_and_layers_follow_the_data_flow(graph):
    files, edges, _ = graph
    pk = package_edges(edges)
    cycle = find_cycle(pk)
    assert cycle is None, "subpackage cycle: " + " -> ".join(cycle)
    subs = {subpackage(m) for m in files} - {"(package)"}
    assert subs <= set(LAYERS), f"subpackages missing from LAYERS: {sorted(subs - set(LAYERS))}"
    wrong = sorted((a, b) for a, bs in pk.items() for b in bs
                   if LAYERS.index(b) > LAYERS.index(a))
    assert not wrong, f"imports against the data flow: {wrong}"


def test_gallery_never_imports_commands(graph):
    _, edges, _ = graph
    bad = sorted((a, b) for a, bs in edges.items() for b in bs
                 if subpackage(a) == "gallery" and subpackage(b) == "commands")
    assert not bad, bad


def test_front_ends_build_scenes_only_through_session(graph):
    _, edges, _ = graph
    bad = sorted((a, b) for a, bs in edges.items() for b in bs
                 if subpackage(a) in FRONT_ENDS and b.split(".", 1)[-1] in BUILDERS
                 and subpackage(b) != subpackage(a))
    assert not bad, f"front ends reaching scene builders directly: {bad}"


def test_no_private_name_imported_across_modules(graph):
    _, _, private = graph
    assert not private, "private names imported: " + ", ".join(
        f"{w} imports {n} from {s}" for w, s, n in private)


def test_the_checks_catch_a_planted_cycle(tmp_path):
    """The same reader on a tiny planted package finds its cycle and its private import."""
    pkg = tmp_path / PKG
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("def f():\n    from skinwrinkles.a.y import _g\n")
    (pkg / "a" / "y.py").write_text("from . import x\n")
    edges, private = import_graph(module_files(pkg))
    assert find_cycle(edges) == ["skinwrinkles.a.x", "skinwrinkles.a.y", "skinwrinkles.a.x"]
    assert private == [("skinwrinkles.a.x", "skinwrinkles.a.y", "_g")]
