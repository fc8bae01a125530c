"""``skinwrinkles view SCENE``: the interactive viewer, or its headless run.

Interactive: a window with the skin, the panels and the texture-space tool
(see :mod:`skinwrinkles.viewer.window`). ``--headless`` runs the same window class on
an offscreen (EGL) window for ``--frames`` frames and writes, through
:class:`~skinwrinkles.io.output.OutputDir`, ``frame_0000.png``... (the skin),
``ui.png`` (the last frame with the panels), ``scene.toml`` (the scene with the
edits, loadable again) and ``view.json`` (frame times, fps, timings, notes).
``--set key=value`` edits go through the viewer's own edit methods, before
the first frame or at frame ``--edit-at``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from skinwrinkles.commands import timings_apart
from skinwrinkles.core.errors import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles view`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.epilog = (
        "In the window: left drag orbits, right drag pans, the wheel zooms; space plays or "
        "pauses, S takes a screenshot (screenshots/), Ctrl+S saves the edited scene, R resets "
        "the camera, F faces the skin. In the texture-space panel: drag a Bezier control "
        "point to move a large wrinkle, drag an arrow's tip to turn or scale a direction "
        "vector (its foot to move it), click elsewhere to add one to the chosen field, "
        "right-click a vector to remove it.")
    parser.add_argument("scene", help="a scene file or a bundled scene name (e.g. hand)")
    parser.add_argument("--headless", action="store_true",
                        help="run offscreen (EGL) without a window, writing frames to --out")
    parser.add_argument("--frames", type=int, default=10,
                        help="headless: number of frames to draw (default 10)")
    parser.add_argument("--out", default="view_out", help="headless: output folder (default view_out)")
    parser.add_argument("--size", type=int, default=None,
                        help="window width and height in pixels (default 512 headless, "
                             "1280 x 800 windowed)")
    parser.add_argument("--texture-size", type=int, default=None,
                        help="size of the height fields the viewer carves (default: the "
                             "scene's fine.size); not saved to the scene")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="edit the scene through the viewer, e.g. --set skin.melanin=0.6 "
                             "--set large.wrinkles.0.depth=1.5 --set fine.wo_max=20 (repeatable)")
    parser.add_argument("--edit-at", type=int, default=0,
                        help="headless: apply the --set edits before this frame (default 0)")
    parser.add_argument("--no-play", action="store_true",
                        help="do not start the animation (headless plays it by default)")
    parser.add_argument("--no-ui", action="store_true", help="headless: do not draw the panels")
    parser.add_argument("--face", action="store_true",
                        help="turn the camera to face the skin (the patch's mean normal) "
                             "instead of the scene's [render] camera")
    parser.add_argument("--carver", choices=("thread", "process"), default="thread",
                        help="where fine-scale edits re-carve in the background: a thread "
                             "(default) or a worker process")
    parser.add_argument("--save", default=None,
                        help="also write the edited scene to this TOML file")


def _check(args) -> None:
    if not 1 <= args.frames <= 100000:
        raise UsageError(f"--frames {args.frames} is out of range [1, 100000]", place="--frames",
                         fix="give a positive number of frames, at most 100000")
    if args.size is not None and not 16 <= args.size <= 4096:
        raise UsageError(f"--size must lie in [16, 4096], got {args.size}", place="--size",
                         fix="give a size such as 512")
    if args.texture_size is not None and not 16 <= args.texture_size <= 16384:
        raise UsageError(f"--texture-size must lie in [16, 16384], got {args.texture_size}",
                         place="--texture-size", fix="give a size such as 512")
    if not 0 <= args.edit_at < max(args.frames, 1):
        raise UsageError(f"--edit-at must lie in [0, {args.frames - 1}]", place="--edit-at",
                         fix="give a frame number below --frames")


def _check_display() -> None:
    """Refuse early, in one line, when there is no display to open a window on."""
    import os
    import sys
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError("no display to open the viewer's window on (DISPLAY is not set)",
                         place="view", fix="run it on a desktop, or add --headless "
                                           "--frames N --out DIR to render offscreen")


def run(args) -> int:
    """Open the interactive viewer, or run it headless for ``--frames`` frames.

    With ``--headless`` the output folder (``--out``) gets the frames, ``ui.png`` and the
    timings.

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
    from skinwrinkles.commands import OUTPUTS, scene_inputs
    from skinwrinkles.io.output import OutputDir
    from skinwrinkles.scene import load_scene
    from skinwrinkles.viewer.model import ViewerModel, parse_setting
    _check(args)
    edits = [parse_setting(s) for s in args.set]
    if not args.headless:
        _check_display()
    scene = load_scene(args.scene)
    out_dir = None
    if args.headless:
        out_dir = OutputDir(args.out, "view", owns=OUTPUTS["view"],
                            inputs=scene_inputs(scene)).check()
    model = ViewerModel(scene, texture_size=args.texture_size, background=True,
                        carver=args.carver)
    if args.headless:
        return _run_headless(args, model, edits, out_dir)
    for key, value in edits:
        model.set_value(key, value)
    model.wait()
    from skinwrinkles.viewer.window import run_window
    size = (args.size, args.size) if args.size else (1280, 800)
    try:
        run_window(model, size, save_path=args.save, face=args.face)
    except Exception as e:  # no display, no GL: say so in one line
        text = f"{type(e).__name__}: {e}"
        if any(w in text.lower() for w in ("display", "glfw", "pyglet", "window")):
            raise UsageError(f"cannot open a window ({text})", place="view",
                             fix="run on a machine with a display, or use --headless") from None
        raise
    finally:
        model.close()
    return 0


def _run_headless(args, model, edits, out_dir) -> int:
    from skinwrinkles.io.output import save_json, save_png8
    from skinwrinkles.viewer.window import HeadlessViewer
    size = args.size or 512
    if not args.no_play:
        model.play()
    fps = float(getattr(model.scene.animation, "fps", 24.0) or 24.0)
    dt = 1.0 / fps
    times = []
    with out_dir as out, HeadlessViewer(model, size, ui=not args.no_ui) as hv:
        if args.face:
            hv.app.face_the_skin()
        for k in range(args.frames):
            if k == args.edit_at and edits:
                for key, value in edits:
                    model.set_value(key, value)
                model.wait()  # the re-carve (if any) swaps in before this frame
            t0 = time.perf_counter()
            img = hv.render(dt if k else 0.0)
            times.append(time.perf_counter() - t0)
            save_png8(out.path(f"frame_{k:04d}.png"), img)
        if not args.no_ui:
            save_png8(out.path("ui.png"), hv.window_image())
        # relative paths in it (the mesh) are relative to --out, where it will be read from
        model.save_scene(out.path("scene.toml"), as_path=out.final("scene.toml"))
        steady = times[1:] or times
        med = statistics.median(steady)
        record = {
            "scene": model.scene.name, "frames": args.frames, "size": size,
            "texture_size": model.texture_size, "vertices": int(len(model.V_rest)),
            "triangles": int(len(model.F)), "edits": [f"{k}={v!r}" for k, v in edits],
            "edit_at": args.edit_at, "median_frame_ms": 1000 * med,
            "fps": 1.0 / med if med > 0 else None, "first_frame_ms": 1000 * times[0],
            "frame_ms": [1000 * t for t in times], "timings_s": model.timings,
            "recarve_s": model.recarve_seconds, "notes": model.notes,
            "animation_s": [0.0, model.duration], "final_time_s": model.time,
            "gl_renderer": hv.app.renderer.gl_renderer(), "ui": not args.no_ui,
        }
        save_json(out.path("view.json"), timings_apart(
            record, "median_frame_ms", "fps", "first_frame_ms", "frame_ms", "timings_s",
            "recarve_s"))
    if args.save:     # only once the output folder is committed
        model.save_scene(args.save)
    print(f"view {model.scene.name}: {args.frames} frames at {size} x {size}, "
          f"{record['fps']:.1f} fps (median {record['median_frame_ms']:.1f} ms), "
          f"written to {Path(args.out)}")
    for note in model.notes:
        print(f"  note: {note}")
    return 0
