"""``skinwrinkles compare A B``: vertex-to-surface distance both ways, with heat maps."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from skinwrinkles.core.errors import UsageError
from skinwrinkles.core.units import UNITS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles compare`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("a", metavar="A", help="first mesh (OBJ, PLY, glTF, GLB)")
    parser.add_argument("b", metavar="B", help="second mesh")
    parser.add_argument("--unit-a", default="mm", choices=UNITS, help="unit of A's coordinates")
    parser.add_argument("--unit-b", default="mm", choices=UNITS, help="unit of B's coordinates")
    parser.add_argument("--json", action="store_true", help="print the statistics as JSON")
    parser.add_argument("--out", metavar="DIR",
                        help="write compare.json and heat maps heat_a.png, heat_b.png here")
    parser.add_argument("--vmax", type=float, default=None,
                        help="top of the heat maps' colour scale in mm (default: 99th percentile)")


def run(args: argparse.Namespace) -> int:
    """Compare two meshes by vertex-to-surface distance, both ways.

    The output folder (``--out``) gets the distances and their heat maps, written as one
    transaction.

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
    from skinwrinkles.commands import OUTPUTS
    from skinwrinkles.experiments.compare import compare, heat_map
    from skinwrinkles.io.meshes import load_mesh
    from skinwrinkles.io.output import OutputDir, save_json

    if args.vmax is not None and not (math.isfinite(args.vmax) and args.vmax > 0):
        raise UsageError(f"--vmax {args.vmax} must be a positive number of millimetres",
                         place="--vmax", fix="give the top of the colour scale, e.g. --vmax 0.5, "
                                             "or leave it out for the 99th percentile")
    out_dir = None
    if args.out:
        out_dir = OutputDir(args.out, "compare", owns=OUTPUTS["compare"],
                            inputs=[args.a, args.b]).check()
    A = load_mesh(args.a, unit=args.unit_a)
    B = load_mesh(args.b, unit=args.unit_b)
    res = compare(A.V, A.F, B.V, B.F)
    report = {"a": str(args.a), "b": str(args.b), "unit": "mm", **res.stats}
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True))
    else:
        print(res.table(Path(args.a).name, Path(args.b).name))
    if args.out:
        vmax = args.vmax if args.vmax is not None else float(
            max(res.stats["a_to_b"]["p95"], res.stats["b_to_a"]["p95"]) * 1.2 or 1.0)
        with out_dir as out:
            save_json(out.path("compare.json"), report)
            heat_map(out.path("heat_a.png"), A.V, A.F, res.d_ab, vmax=vmax,
                     title=f"{Path(args.a).name}: distance to {Path(args.b).name}")
            heat_map(out.path("heat_b.png"), B.V, B.F, res.d_ba, vmax=vmax,
                     title=f"{Path(args.b).name}: distance to {Path(args.a).name}")
        if not args.json:
            print(f"wrote {', '.join(out.written)} to {args.out}")
    return 0
