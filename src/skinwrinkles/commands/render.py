"""``skinwrinkles render SCENE --out DIR``: offscreen frames, an MP4 and their timings.

Builds everything the scene describes (texture space, fine-scale height
fields, large-scale wrinkles with refinement, the animation) through
:class:`skinwrinkles.session.Session` (the same runtime the viewer edits
and draws, so a scene looks the same in both), then per frame: the CPU update
(pose, shrinkage, modulation, displacement, normals) and the draw through
:class:`skinwrinkles.render.renderer.Renderer` on a headless EGL context.

``--set section.key=value`` (repeatable) changes the scene first, validated as
the scene file is (``--set skin.melanin=0.8 --set render.brdf=lafortune``).

Writes, through :class:`skinwrinkles.io.output.OutputDir` (all or nothing):
``frame_0000.png`` ..., ``render.mp4`` (H.264 through imageio-ffmpeg) and
``render.json``: frames per second of the whole frame, the median CPU update
and the median draw (including the read-back) in milliseconds, the GL
renderer's name, the mesh size and the frame times.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from skinwrinkles.commands import timings_apart
from skinwrinkles.session import RenderResult, render_scene

__all__ = ["add_arguments", "run", "render_scene", "RenderResult", "apply_settings"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles render`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("scene", help="scene file (.toml) or bundled scene name (e.g. hand)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--frames", type=int, default=None,
                        help="number of frames (default: the scene's animation.frames)")
    parser.add_argument("--size", type=int, default=None,
                        help="image width and height in pixels (default: render.size, 512)")
    parser.add_argument("--texture-size", type=int, default=None,
                        help="size of the fine-scale height fields (default: fine.size)")
    parser.add_argument("--fps", type=float, default=None,
                        help="frame rate of the MP4 (default: the scene's animation.fps)")
    parser.add_argument("--no-video", action="store_true", help="write the PNG frames only")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="change the scene before rendering, e.g. --set skin.melanin=0.8 "
                             "--set render.brdf=lafortune --set large.wrinkles.0.depth=1.5 "
                             "(repeatable)")


def apply_settings(scene, settings: list[str]):
    """``scene`` with ``section.key=value`` edits applied and validated as the file is.

    Parameters
    ----------
    scene : Scene
        The scene.
    settings : list of str
        ``--set`` edits; ``large.wrinkles.0.depth=1.5`` indexes arrays of tables.

    Returns
    -------
    Scene
        A new scene (``scene`` itself when there are no edits).

    Raises
    ------
    UsageError
        A malformed edit.
    SceneError
        A key or value the scene rejects.
    """
    from skinwrinkles.core.errors import UsageError
    from skinwrinkles.scene import scene_from_dict
    from skinwrinkles.viewer.model import parse_setting
    if not settings:
        return scene
    table = scene.to_dict()
    for text in settings:
        key, value = parse_setting(text)
        parts = key.replace("[", ".").replace("]", "").split(".")
        if len(parts) < 2:
            raise UsageError(f"'--set {text}' needs section.key", place="--set",
                             fix="write it as section.key=value, e.g. skin.melanin=0.4")
        node = table.setdefault(parts[0], {})
        for i, part in enumerate(parts[1:-1], start=1):
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise UsageError(f"'--set {text}': {'.'.join(parts[:i])} has no entry "
                                     f"{part}", place="--set",
                                     fix=f"give an index below {len(node)}")
                node = node[int(part)]
            elif isinstance(node, dict):
                node = node.setdefault(part, {})
            else:
                break
            _check_container(node, text, parts[:i + 1])
        _check_container(node, text, parts[:-1])
        if isinstance(node, list):
            raise UsageError(f"'--set {text}' names a list, not a key", place="--set",
                             fix="add the index, e.g. large.wrinkles.0.depth=1.5")
        node[parts[-1]] = value
    return scene_from_dict(table, file="--set" if scene.path is None else
                           f"{scene.path} (with --set)", path=scene.path)


def _check_container(node, text: str, path: list[str]) -> None:
    """A ``--set`` path that goes on past a number or a string is refused, in one line."""
    from skinwrinkles.core.errors import UsageError
    if not isinstance(node, (dict, list)):
        key = ".".join(path)
        raise UsageError(f"'--set {text}': {key} is a {type(node).__name__} "
                         f"({node!r:.40}), not a table", place="--set",
                         fix=f"set {key} itself, e.g. --set {key}=VALUE")


def _check_args(args) -> None:
    from skinwrinkles.core.errors import UsageError
    if args.frames is not None and not 1 <= args.frames <= 100000:
        raise UsageError(f"--frames {args.frames} is out of range", place="--frames",
                         fix="give 1 to 100000 frames")
    if args.size is not None and not 16 <= args.size <= 4096:
        raise UsageError(f"--size {args.size} is out of range", place="--size",
                         fix="give 16 to 4096 pixels")
    if args.texture_size is not None and not 16 <= args.texture_size <= 8192:
        raise UsageError(f"--texture-size {args.texture_size} is out of range",
                         place="--texture-size", fix="give 16 to 8192 texels")
    if args.fps is not None and not 0 < args.fps <= 240:
        raise UsageError(f"--fps {args.fps} is out of range", place="--fps",
                         fix="give a frame rate in (0, 240]")


def run(args: argparse.Namespace) -> int:
    """Render a scene's frames offscreen, with an MP4 and their timings.

    The output folder (``--out``) gets the frames, the video and the timings, written as
    one transaction.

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
    from skinwrinkles.io.output import OutputDir, save_json, save_png8
    from skinwrinkles.scene import load_scene

    _check_args(args)
    scene = apply_settings(load_scene(args.scene), args.set)
    out_dir = OutputDir(args.out, "render", owns=OUTPUTS["render"],
                        inputs=scene_inputs(scene)).check()
    fps_video = float(args.fps or getattr(scene.animation, "fps", 24.0) or 24.0)
    with out_dir as out:
        writer = None
        video = None
        if not args.no_video:
            video = out.path("render.mp4")

        def on_frame(k: int, img: np.ndarray) -> None:
            nonlocal writer
            save_png8(out.path(f"frame_{k:04d}.png"), img)
            if video is not None:
                if writer is None:
                    import imageio_ffmpeg
                    h, w = img.shape[:2]
                    writer = imageio_ffmpeg.write_frames(
                        str(video), (w, h), fps=fps_video, codec="libx264",
                        pix_fmt_out="yuv420p", quality=8, macro_block_size=1,
                        ffmpeg_log_level="error")
                    writer.send(None)  # start the encoder
                writer.send(np.ascontiguousarray(img))

        try:
            res = render_scene(scene, frames=args.frames, size=args.size,
                               texture_size=args.texture_size, keep_images=False,
                               on_frame=on_frame, progress=True)
        finally:
            if writer is not None:
                writer.close()
        record = {**res.info, **res.summary(), "frames": len(res.times),
                  "animation_times_s": res.times.tolist(),
                  "update_ms": [1000 * x for x in res.update_s],
                  "draw_ms": [1000 * x for x in res.draw_s],
                  "video": None if video is None else "render.mp4",
                  "video_fps": fps_video, "settings": list(args.set),
                  "note": "fps is of the whole frame (CPU update + draw + read-back), "
                          "medians over the frames after the first"}
        save_json(out.path("render.json"), timings_apart(
            record, "fps", "median_frame_ms", "median_update_ms", "median_draw_ms",
            "first_frame_ms", "update_ms", "draw_ms", "build_s", "timings_s"))
    s = res.summary()
    print(f"render {scene.name}: {len(res.times)} frames at {res.info['size']} x "
          f"{res.info['size']} ({res.info['triangles']} triangles), "
          f"{s['fps']:.1f} fps (update {s['median_update_ms']:.1f} ms + draw "
          f"{s['median_draw_ms']:.1f} ms) on {res.info['gl_renderer']}, "
          f"written to {Path(args.out)}")
    for note in res.info.get("notes", []):
        print(f"  note: {note}")
    return 0
