"""``skinwrinkles blender-addon --out DIR``: the Blender add-on as an installable zip."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles blender-addon`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")


def run(args: argparse.Namespace) -> int:
    """Write ``DIR/skinwrinkles_wrinkles.zip`` (install it in Blender: Preferences > Add-ons).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (see :func:`add_arguments`).

    Returns
    -------
    int
        Exit code: 0 on success.
    """
    import zipfile
    from pathlib import Path

    from skinwrinkles.commands import OUTPUTS
    from skinwrinkles.export import blender_addon
    from skinwrinkles.io.output import OutputDir

    source = Path(blender_addon.__file__).read_text(encoding="utf-8")
    with OutputDir(args.out, "blender-addon", owns=OUTPUTS["blender-addon"]).check() as out:
        dest = out.path("skinwrinkles_wrinkles.zip")
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
            # a fixed date: the same add-on gives the same bytes
            info = zipfile.ZipInfo("skinwrinkles_wrinkles/__init__.py", (2002, 10, 9, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, source)
    print(f"wrote {args.out}/skinwrinkles_wrinkles.zip: in Blender, Edit > Preferences > "
          "Add-ons > Install, then File > Import > skinwrinkles animated glTF")
    return 0
