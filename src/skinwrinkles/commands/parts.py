"""``skinwrinkles parts``: list the bundled body parts and the bundled scenes."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles parts`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("--json", action="store_true",
                        help="print the table as JSON instead of text")


def _rows() -> list[dict]:
    from skinwrinkles.mesh.parts import load_part, part_names
    rows = []
    for name in part_names():
        p = load_part(name)
        rows.append({"name": name, "vertices": p.n_vertices, "triangles": p.n_faces,
                     "bones": len(p.bone_names), "targets": len(p.targets),
                     "description": p.description})
    return rows


def _scenes() -> list[tuple[str, str]]:
    """(name, description) of each bundled scene, read from its [scene] table."""
    import tomllib
    from importlib import resources

    from skinwrinkles.scene import scene_names
    out = []
    root = resources.files("skinwrinkles") / "scenes"
    for name in scene_names():
        try:
            table = tomllib.loads((root / f"{name}.toml").read_text())
            desc = str(table.get("scene", {}).get("description", ""))
        except (OSError, tomllib.TOMLDecodeError):
            desc = "(unreadable)"
        out.append((name, desc))
    return out


def run(args: argparse.Namespace) -> int:
    """List the bundled body parts and the bundled scenes.


    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (see :func:`add_arguments`).

    Returns
    -------
    int
        Exit code: 0 on success (a user error raises, and the command line prints it as one
        line).
    """
    rows = _rows()
    scenes = _scenes()
    if args.json:
        import json
        print(json.dumps({"parts": rows,
                          "scenes": [{"name": n, "description": d} for n, d in scenes]},
                         indent=2))
        return 0
    print("Bundled body parts (MakeHuman hm08, CC0; millimetres):")
    head = f"  {'name':<9} {'vertices':>8} {'triangles':>9} {'bones':>5} {'targets':>7}  description"
    print(head)
    for r in rows:
        print(f"  {r['name']:<9} {r['vertices']:>8} {r['triangles']:>9} {r['bones']:>5} "
              f"{r['targets']:>7}  {r['description']}")
    print()
    print("Bundled scenes (use the name wherever a scene is asked for):")
    for n, d in scenes:
        print(f"  {n:<12} {d}")
    return 0
