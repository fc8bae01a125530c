"""``skinwrinkles render SCENE --out DIR``: offscreen frames, an MP4 and their timings.

Builds everything the scene describes (texture space, fine-scale height
fields, large-scale wrinkles with refinement, the animation) through
:class:`skinwrinkles.viewer.model.ViewerModel` (the same model the viewer
draws, so a scene looks the same in both), then per frame: the CPU update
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
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["add_arguments", "run", "render_scene", "RenderResult", "apply_settings"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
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


class RenderResult:
    """Images and timings of :func:`render_scene`.

    Attributes
    ----------
    images : list of (size, size, 3) uint8
    times : (frames,) float, the animation times rendered (s)
    update_s, draw_s : list of float
        Per frame: CPU update (pose, shrinkage, modulation, displacement,
        normals, vertex upload) and draw including the read-back, seconds.
    info : dict
        Mesh and setup facts (vertices, triangles, texture size, notes, GL renderer).
    """

    def __init__(self) -> None:
        self.images: list[np.ndarray] = []
        self.times: np.ndarray = np.zeros(0)
        self.update_s: list[float] = []
        self.draw_s: list[float] = []
        self.info: dict[str, Any] = {}

    def summary(self) -> dict[str, Any]:
        """Medians over the frames after the first (which compiles shaders)."""
        up = self.update_s[1:] or self.update_s
        dr = self.draw_s[1:] or self.draw_s
        mu = statistics.median(up) if up else 0.0
        md = statistics.median(dr) if dr else 0.0
        whole = [a + b for a, b in zip(up, dr)]
        mw = statistics.median(whole) if whole else 0.0
        return {"fps": 1.0 / mw if mw > 0 else None,
                "median_frame_ms": 1000 * mw,
                "median_update_ms": 1000 * mu,
                "median_draw_ms": 1000 * md,
                "first_frame_ms": 1000 * (self.update_s[0] + self.draw_s[0]) if self.draw_s else None}


def render_scene(scene, frames: int | None = None, size: int | None = None,
                 texture_size: int | None = None, times=None, renderer=None,
                 model=None, keep_images: bool = True,
                 on_frame: Callable[[int, np.ndarray], None] | None = None,
                 progress: bool = False) -> RenderResult:
    """Render a scene's animation offscreen.

    Parameters
    ----------
    scene : skinwrinkles.scene.Scene
    frames : int, optional
        Default ``scene.animation.frames`` (1 for a scene without animation).
    size : int, optional
        Image size; default ``scene.render.size``.
    texture_size : int, optional
        Height-field size; default ``scene.fine.size``.
    times : sequence of float, optional
        Animation times to render instead of ``frames`` evenly spread ones.
    renderer : Renderer, optional
        Reuse a renderer (and its GL context).
    model : ViewerModel, optional
        Reuse an already built model of ``scene`` (it is not rebuilt).
    keep_images : bool
        Keep the images in the result (False: only pass them to ``on_frame``).
    on_frame : callable(k, image), optional
        Called with each frame as it is read back.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    RenderResult
    """
    import dataclasses

    from skinwrinkles.render.camera import OrbitCamera
    from skinwrinkles.render.renderer import Renderer
    from skinwrinkles.viewer.model import ViewerModel

    t0 = time.perf_counter()
    own_model = model is None
    if own_model:
        model = ViewerModel(scene, texture_size=texture_size, background=False)
    build_s = time.perf_counter() - t0
    params = model.scene.render
    if size is not None:
        params = dataclasses.replace(params, size=int(size))
    res = RenderResult()
    if times is None:
        animator = getattr(model, "animator", None)
        n = frames if frames is not None else (model.scene.animation.frames if animator else 1)
        if animator is not None and getattr(animator, "keys", None):
            from skinwrinkles.motion.animation import frame_times
            times = frame_times(model.scene.animation, animator.keys, n)
        else:
            times = np.zeros(n)
    res.times = np.asarray(times, dtype=np.float64)
    own = renderer is None
    rend = Renderer(size=params.size) if own else renderer
    try:
        h = model.heights
        rend.set_mesh(model.F, model.UV, wrap_u=model.wrap_u)
        # r of the fine wrinkles: [fine] r_fine (as the frame updater uses), else [animation]
        r_fine = float(getattr(model.scene.fine, "r_fine",
                               getattr(model.scene.animation, "r_fine", 0.5)))
        combine = getattr(model.scene.fine, "combine", "sum")
        rend.set_heights(h[0], h[1] if len(h) > 1 else None, r=r_fine,
                         combine=combine if combine in ("sum", "min") else "sum")
        cam = OrbitCamera.from_params(params, model.V_rest)
        it = res.times
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=len(it), desc="render", unit="frame", file=sys.stderr)
        for k, t in enumerate(it):
            t1 = time.perf_counter()
            model.time = float(t)
            fr = model.frame()
            rend.update(fr.V, fr.N, fr.s_fine)
            t2 = time.perf_counter()
            rend.draw(params, cam, model.scene.skin)
            img = rend.read()
            t3 = time.perf_counter()
            res.update_s.append(t2 - t1)
            res.draw_s.append(t3 - t2)
            if keep_images:
                res.images.append(img)
            if on_frame is not None:
                on_frame(k, img)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        res.info = {"scene": model.scene.name, "vertices": int(len(model.V_rest)),
                    "triangles": int(len(model.F)), "size": int(params.size),
                    "texture_size": int(np.shape(h[0])[0]), "build_s": build_s,
                    "timings_s": dict(getattr(model, "timings", {})),
                    "notes": list(getattr(model, "notes", [])),
                    "gl_renderer": rend.gl_renderer(), "brdf": params.brdf,
                    "shadows": bool(params.shadows), "bump": float(params.bump),
                    "bump_enabled": bool(params.bump_enabled)}
    finally:
        if own:
            rend.release()
        if own_model:
            model.close()
    return res


def apply_settings(scene, settings: list[str]):
    """``scene`` with ``section.key=value`` edits applied and validated as the file is.

    ``large.wrinkles.0.depth=1.5`` indexes arrays of tables. Raises UsageError
    for a malformed edit and SceneError for a key or value the scene rejects.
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
            else:
                node = node.setdefault(part, {})
        if isinstance(node, list):
            raise UsageError(f"'--set {text}' names a list, not a key", place="--set",
                             fix="add the index, e.g. large.wrinkles.0.depth=1.5")
        node[parts[-1]] = value
    return scene_from_dict(table, file="--set" if scene.path is None else
                           f"{scene.path} (with --set)", path=scene.path)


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
    from skinwrinkles.io.output import OutputDir, save_json, save_png8
    from skinwrinkles.scene import load_scene

    _check_args(args)
    scene = apply_settings(load_scene(args.scene), args.set)
    fps_video = float(args.fps or getattr(scene.animation, "fps", 24.0) or 24.0)
    with OutputDir(args.out, "render") as out:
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
        save_json(out.path("render.json"), record)
    s = res.summary()
    print(f"render {scene.name}: {len(res.times)} frames at {res.info['size']} x "
          f"{res.info['size']} ({res.info['triangles']} triangles), "
          f"{s['fps']:.1f} fps (update {s['median_update_ms']:.1f} ms + draw "
          f"{s['median_draw_ms']:.1f} ms) on {res.info['gl_renderer']}, "
          f"written to {Path(args.out)}")
    for note in res.info.get("notes", []):
        print(f"  note: {note}")
    return 0
