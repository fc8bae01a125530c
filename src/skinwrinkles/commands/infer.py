"""``skinwrinkles infer``: direction fields and large wrinkles from how the skin compresses.

Two forms::

    skinwrinkles infer SCENE --out DIR
    skinwrinkles infer --rest REST --pose POSE [--pose POSE ...] --unit UNIT --out DIR

The first takes the scene's animation frames as the poses (the first frame is
the rest pose that gives r); the second takes plain mesh files of one topology
(they may have no UVs and holes such as eyes and mouth), mapped with the
defaults that work on a face, overridable with ``--set mapping.KEY=VALUE``.
``--set infer.KEY=VALUE`` changes the inference (threshold, wavelength, ...;
docs/guide.md, "Wrinkles from motion").

Writes ``inferred.toml`` (an ordinary scene: the inferred ``[[field]]`` and
``[[large.wrinkles]]``), ``compression_NN.png`` (the compression magnitude and
direction over the mapped mesh per pose, with the inferred wrinkles drawn over)
and ``infer.json`` (per wrinkle: ``control_points_uv`` n x 4 x 2, ``polyline``
k x 3 mm on the rest surface, ``depth``, ``width``, ``r``, ``s_full`` and the pose).
"""

from __future__ import annotations

import argparse
import tomllib

import numpy as np

from skinwrinkles.commands import OUTPUTS, scene_inputs, timings_apart
from skinwrinkles.core.errors import UsageError
from skinwrinkles.core.params import from_mapping, to_mapping
from skinwrinkles.core.units import UNITS
from skinwrinkles.inference.figures import compression_figure
from skinwrinkles.inference.infer import InferOptions
from skinwrinkles.inference.scenes import infer_meshes, infer_scene, inferred_toml
from skinwrinkles.io.output import OutputDir, save_json

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles infer`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("scene", metavar="SCENE", nargs="?", default=None,
                        help="scene file or bundled scene name (its animation gives the poses)")
    parser.add_argument("--rest", metavar="REST", help="rest mesh file (instead of a scene)")
    parser.add_argument("--pose", metavar="POSE", action="append", default=[],
                        help="posed mesh file of the rest's topology (repeatable)")
    parser.add_argument("--unit", default="mm", choices=UNITS,
                        help="unit of the mesh files (default mm)")
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")
    parser.add_argument("--frames", type=int, default=None, metavar="N",
                        help="animation frames used as poses (default the scene's)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="infer.KEY=VALUE (threshold, wavelength, ...) or, with --rest, "
                             "mapping.KEY=VALUE")


def _value(text: str):
    try:
        return tomllib.loads(f"x = {text}")["x"]
    except tomllib.TOMLDecodeError:
        return text


def _settings(items: list[str]) -> tuple[dict, dict]:
    infer, mapping = {}, {}
    for text in items:
        key, eq, value = text.partition("=")
        sect, dot, name = key.strip().partition(".")
        if not eq or not dot or not name:
            raise UsageError(f"'--set {text}' needs section.key=value", place="--set",
                             fix="write e.g. --set infer.wavelength=8")
        if sect == "infer":
            infer[name] = _value(value.strip())
        elif sect == "mapping":
            mapping[name] = _value(value.strip())
        else:
            raise UsageError(f"'--set {text}': infer takes infer.* and mapping.* keys",
                             place="--set", fix="write e.g. --set infer.threshold=0.1")
    return infer, mapping


def run(args: argparse.Namespace) -> int:
    """Infer a scene's direction fields and large wrinkles from its poses.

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
    inf, mapping = _settings(args.set)
    opts = from_mapping(InferOptions, inf, where="infer", file="--set")
    if args.frames is not None and args.frames < 1:
        raise UsageError(f"--frames must be 1 or more, got {args.frames}", place="--frames",
                         fix="give a whole number such as 24")
    if args.scene and args.rest:
        raise UsageError("give a SCENE or --rest with --pose, not both", place="SCENE",
                         fix="drop the scene, or drop --rest and --pose")
    if args.scene:
        if args.pose:
            raise UsageError("--pose goes with --rest, not with a scene", place="--pose",
                             fix="give --rest REST, or leave --pose out")
        if mapping:
            raise UsageError("--set mapping.* goes with --rest; a scene has its own [mapping]",
                             place="--set", fix="edit the scene's [mapping] instead")
        from skinwrinkles.scene import load_scene
        scene0 = load_scene(args.scene)
        inputs = scene_inputs(scene0)
        scene, res, info = infer_scene(scene0, opts, frames=args.frames)
        poses = [f"t={t:.3f}s" for t in info["times"]]
        source = scene0.name
    elif args.rest:
        if not args.pose:
            raise UsageError("--rest needs at least one --pose", place="--pose",
                             fix="add --pose POSE (a posed mesh of the rest's topology)")
        inputs = [args.rest, *args.pose]
        scene, res, info = infer_meshes(args.rest, args.pose, args.unit, mapping, opts)
        poses = list(args.pose)
        source = str(args.rest)
    else:
        raise UsageError("nothing to infer from", place="SCENE",
                         fix="give a scene, or --rest REST --pose POSE")
    from pathlib import Path
    out_dir = OutputDir(args.out, "infer", owns=OUTPUTS["infer"],
                        inputs=[Path(p) for p in inputs]).check()
    bare_uv, bare_F, wrap = info["UV"], info["F"], info["wrap_u"]
    c = res.vertex_compression
    vmax = float(max(c.max(), 1e-6))
    record = {
        "source": source, "poses": poses, "vertices": info["vertices"],
        "triangles": info["triangles"], "options": to_mapping(opts),
        "max_compression_per_pose": [float(x) for x in c.max(axis=1)],
        "fields": [{"name": f.name, "vectors": len(f.vectors)} for f in res.fields],
        "wrinkles": [iw.record(poses) for iw in res.wrinkles],
        "scene_wrinkles": len(scene.large.wrinkles),
        "timings": {"infer_s": res.seconds},
    }
    if "mapping" in info:
        record["mapping"] = info["mapping"]
    with out_dir as out:
        toml = out.path("inferred.toml")
        toml.write_text(inferred_toml(scene, res, Path(args.out)))
        figs = []
        for k in range(len(c)):
            mine = [iw for iw in res.wrinkles if iw.pose == k]
            if len(c) > 8 and not mine and k not in (0, int(np.argmax(c.max(axis=1)))):
                continue      # long animations: the poses that gave wrinkles, rest and peak
            name = f"compression_{k:02d}.png"
            compression_figure(out.path(name), bare_uv, bare_F, c[k], res.vertex_direction[k],
                               mine, f"{source}: pose {poses[k]} (max compression "
                               f"{c[k].max():.2f}), {len(mine)} wrinkles", vmax=vmax,
                               wrap_u=wrap)
            figs.append(name)
        record["figures"] = figs
        save_json(out.path("infer.json"), timings_apart(record))
    if "why" in info.get("mapping", {}):
        print(f"{source}: {info['mapping']['why']}")
    print(f"{source}: {len(poses)} poses, largest compression {vmax:.2f}; "
          f"{len(res.wrinkles)} wrinkles ({len(scene.large.wrinkles)} Bezier pieces), "
          f"{sum(len(f.vectors) for f in res.fields)} direction vectors in "
          f"{res.seconds['total']:.2f} s")
    print(f"wrote {', '.join(out.written)} to {args.out}")
    return 0
