"""``skinwrinkles forehead``: the paper's forehead experiment (Figures 11, 12) on ICT-FaceKit."""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles forehead`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("--out", metavar="DIR", default="forehead_out",
                        help="where to write the figures and forehead.json (default forehead_out)")
    parser.add_argument("--quick", action="store_true",
                        help="fit only N = 3 wrinkles, with few evaluations")
    parser.add_argument("--scene", default="forehead",
                        help="scene with the hand-placed wrinkles ([large]); default: the bundled "
                             "forehead scene")
    parser.add_argument("--cutoff", type=float, default=None,
                        help="low-pass cut-off wavelength in mm (default 30)")
    parser.add_argument("--fit", default=None, metavar="N,N,...",
                        help="numbers of wrinkles to fit (default 2,3,4,5)")
    parser.add_argument("--no-refine", action="store_true",
                        help="skip the refined-mesh variants")


def run(args: argparse.Namespace) -> int:
    """Run the paper's forehead experiment (Figures 11, 12) on ICT-FaceKit.

    The output folder (``--out``) gets its figures and ``forehead.json``, written as one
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
    from skinwrinkles.commands import OUTPUTS, scene_inputs, timings_apart
    from skinwrinkles.core.errors import SceneError, UsageError
    from skinwrinkles.experiments.forehead import ForeheadOptions, run_experiment
    from skinwrinkles.gallery.forehead import notes, write_figures
    from skinwrinkles.io.output import OutputDir, save_json
    from skinwrinkles.core.params import from_mapping
    from skinwrinkles.scene import load_scene

    table = {}
    if args.cutoff is not None:
        table["cutoff"] = args.cutoff
    if args.fit is not None:
        try:
            table["counts"] = [int(x) for x in args.fit.split(",") if x.strip()]
            if not table["counts"]:
                raise ValueError("empty")
        except ValueError:
            raise UsageError(f"--fit {args.fit!r} is not a list of numbers", place="--fit",
                             fix="write e.g. --fit 2,3,4") from None
    if args.no_refine:
        table["refine"] = False
    flags = {"cutoff": "--cutoff", "counts": "--fit", "refine": "--no-refine"}
    try:
        opts = from_mapping(ForeheadOptions, table)
    except SceneError as e:  # it names a key; on the command line that key is a flag
        key = (e.place or "").split("[")[0]
        raise UsageError(e.problem, place=flags.get(key, e.place), fix=e.fix) from None
    sc = load_scene(args.scene)
    out_dir = OutputDir(args.out, "forehead", owns=OUTPUTS["forehead"],
                        inputs=scene_inputs(sc)).check()
    res = run_experiment(opts, hand=sc.large.wrinkles, large=sc.large, quick=args.quick,
                         progress=lambda s: print(s, file=sys.stderr))
    with out_dir as out:
        write_figures(out.path, res)
        save_json(out.path("forehead.json"), timings_apart(res.summary, "**.seconds"))
    for line in notes(res.summary).values():
        print(line)
    print(f"wrote {len(out.written)} files to {args.out}")
    return 0
