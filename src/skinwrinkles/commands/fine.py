"""``skinwrinkles fine SCENE --out DIR``: carve the fine-scale wrinkles (Section 5).

Writes, through :class:`~skinwrinkles.io.output.OutputDir`:

* ``height_1.png``, ``height_2.png``: each direction field's height image
  (16-bit greyscale, 1 = untouched skin, row 0 at v = 1);
* ``height.png``: their superimposition (``fine.combine``);
* ``normal.png``: its tangent-space normal map (16-bit RGB, +x = +u, +y = +v,
  OpenGL convention), for a furrow of height 0 being ``fine.bump_depth_mm`` deep;
* ``preview_*.png``: 8-bit copies to look at;
* ``fine.json``: the parameters, the seed, the number of furrows of each field,
  the texel size on the skin and the time of each phase; for a scene with
  ``[multipart]`` also the part carved first and the seam measurement;
* with ``--exr``: ``height_1.exr``, ``height_2.exr``, ``height.exr``, ``normal.exr``.

With ``mapping.method = "uv"`` over several UDIM tiles every image is written once
per tile, the tile in its name (``height.1001.png``, ``normal.1002.png``,
``height_1.1001.exr``, ...), each ``fine.size`` texels across, in the file's UV
layout; ``fine.json`` lists ``udim_tiles`` and the ``tile_size``.

Memory (issue 17): the carving holds about 23 bytes a texel for two fields
(:func:`~skinwrinkles.core.resources.carving_bytes`); the superimposition and the
normal map are made strip by strip from the kept per-field heights and every PNG
is streamed row by row, each map with its 8-bit preview from the same strips
(:func:`~skinwrinkles.io.output.save_png_variants`), several compressed at once in
threads, so no other full-size image is held (``--exr``
still builds each float32 EXR image whole, up to 12 bytes a texel more). The
files are the same bytes whatever the strips and the thread count.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from skinwrinkles.commands import timings_apart



def _carved_fraction(r) -> float:
    """The fraction of a field's mapped texels that a furrow lowered (below 0.999)."""
    n = int(np.count_nonzero(r.mask))
    if n == 0:
        return 0.0
    return float(np.count_nonzero((r.height < 0.999) & r.mask) / n)


def _rows(H: int, W: int, channels: int = 1):
    """Row ranges (r0, r1) of strips of about 4 MiB of float64."""
    step = max(1, (1 << 22) // (8 * W * channels))
    return [(r0, min(r0 + step, H)) for r0 in range(0, H, step)]


def _write_maps(out, heights, combine: str, depth_px: float, wrap_u: bool, exr: bool,
                tile: int | None = None) -> None:
    """Write the height, normal and preview images, strip by strip, several at once.

    With ``tile`` (a UDIM tile; ``heights`` are that tile's blocks of the maps) every
    name gets the tile: ``height.1001.png``, ``normal.1001.png``, ...

    Nothing of the whole image's size is made (the superimposition and the normal map
    are computed per strip of rows, from the kept per-field heights), and the PNGs
    are compressed concurrently in threads (zlib releases the GIL); each file's
    bytes are those of writing the whole image at once.
    """
    from skinwrinkles.io.output import save_exr, save_png_variants
    from skinwrinkles.texture.uv import tile_file_name
    from skinwrinkles.wrinkles.furrows import combined_rows, normal_map_rows

    def name_of(name: str) -> str:
        return tile_file_name(name, tile)

    H, W = heights[0].shape

    def field(h):
        return lambda: (h[r0:r1] for r0, r1 in _rows(H, W))

    def combo():
        return (combined_rows(heights, combine, r0, r1) for r0, r1 in _rows(H, W))

    def normals():
        return (normal_map_rows(heights, combine, r0, r1, depth_px, wrap_u)
                for r0, r1 in _rows(H, W, 3))

    # (16-bit name, 8-bit preview name, shape, strips), the biggest first: each strip
    # is made once for the map and its preview
    jobs = [("normal.png", "preview_normal.png", (H, W, 3), normals)]
    for k, h in enumerate(heights):
        jobs.append((f"height_{k + 1}.png", f"preview_height_{k + 1}.png", (H, W), field(h)))
    jobs.append(("height.png", "preview_height.png", (H, W), combo))
    order = [n for k in range(len(heights)) for n in (f"height_{k + 1}.png",
                                                      f"preview_height_{k + 1}.png")]
    order += ["height.png", "preview_height.png", "normal.png", "preview_normal.png"]
    paths = {name: out.path(name_of(name)) for name in order}   # (in the order listed)

    def write(job) -> None:
        name16, name8, shape, strips = job
        save_png_variants([(paths[name16], 16), (paths[name8], 8)], shape, strips())

    n = max(1, min(len(jobs), os.cpu_count() or 1))
    if n == 1:
        for job in jobs:
            write(job)
    else:
        with ThreadPoolExecutor(max_workers=n) as pool:
            futures = [pool.submit(write, job) for job in jobs]
            try:
                for f in futures:
                    f.result()
            except BaseException:           # an error or an interrupt: start no more files
                for f in futures:
                    f.cancel()
                raise
    if exr:
        for k, h in enumerate(heights):
            save_exr(out.path(name_of(f"height_{k + 1}.exr")), h)
        img = np.empty((H, W), np.float32)
        for r0, r1 in _rows(H, W):
            img[r0:r1] = combined_rows(heights, combine, r0, r1)
        save_exr(out.path(name_of("height.exr")), img)
        del img
        img = np.empty((H, W, 3), np.float32)
        for r0, r1 in _rows(H, W, 3):
            img[r0:r1] = normal_map_rows(heights, combine, r0, r1, depth_px, wrap_u)
        save_exr(out.path(name_of("normal.exr")), img)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles fine`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("scene", metavar="SCENE", help="scene file or bundled scene name")
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")
    parser.add_argument("--size", type=int, default=None,
                        help="height image side in texels (overrides fine.size; 16..16384)")
    parser.add_argument("--seed", type=int, default=None, help="overrides the scene's seed")
    parser.add_argument("--exr", action="store_true", help="also write 32-bit float EXR files")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Carve a scene's fine-scale wrinkles (Section 5).

    The output folder (``--out``) gets the height and normal images and their report,
    written as one transaction.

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
    from skinwrinkles.core.errors import UsageError
    from skinwrinkles.session import Session
    from skinwrinkles.io.output import OutputDir, save_json
    from skinwrinkles.core.params import to_mapping
    from skinwrinkles.scene import load_scene

    if args.size is not None and not 16 <= args.size <= 16384:
        raise UsageError(f"--size {args.size} is out of range [16, 16384]", place="--size",
                         fix="give a size such as 512, 1024 or 2048")
    if args.seed is not None and not 0 <= args.seed < 2**32:
        raise UsageError(f"--seed {args.seed} is out of range [0, 2^32)", place="--seed",
                         fix="give a non-negative integer")
    scene = load_scene(args.scene)
    out_dir = OutputDir(args.out, "fine", owns=OUTPUTS["fine"],
                        inputs=scene_inputs(scene)).check()
    bar = None
    if not args.quiet:
        from tqdm import tqdm
        bar = tqdm(total=1000, desc="carving", unit="‰", leave=False,
                   bar_format="{desc}{percentage:3.0f}%|{bar}| {elapsed}")

    def progress(label: str, fraction: float) -> None:
        if bar is not None:
            bar.set_description(f"carving {label}")
            bar.n = int(round(1000 * min(max(fraction, 0.0), 1.0)))
            bar.refresh()

    t_all = time.perf_counter()
    try:
        cs = Session(scene, size=args.size).carved(size=args.size, seed=args.seed,
                                                   progress=progress)
    finally:
        if bar is not None:
            bar.close()
    part = cs.part
    p = part.params
    t0 = time.perf_counter()
    heights = part.heights()
    depth_px = p.bump_depth_mm / cs.texel_mm if cs.texel_mm > 0 else 1.0
    t_post = time.perf_counter() - t0
    t0 = time.perf_counter()
    from skinwrinkles.texture.uv import TextureSpace, tile_blocks
    # several UDIM tiles: one image per tile, the tile's block of the packed maps
    tiles = tile_blocks(TextureSpace(part.uv, part.wrap_u, udim=cs.udim), heights)
    with out_dir as out:
        for tile, blocks in tiles:
            _write_maps(out, blocks, p.combine, depth_px, part.wrap_u, args.exr, tile=tile)
        timings = dict(cs.timings)
        timings["superimpose_normal_map_s"] = t_post    # (now made strip by strip in write_s)
        record = {
            "scene": scene.name, "scene_file": str(scene.path) if scene.path else None,
            "seed": scene.seed if args.seed is None else args.seed,
            "size": p.size, "wrap_u": part.wrap_u, "params": to_mapping(p),
            "udim_tiles": [t for t, _ in tiles if t is not None],
            "tile_size": int(tiles[0][1][0].shape[0]) if heights else p.size,
            "pixel_scale": p.scale(), "texel_mm": cs.texel_mm,
            "normal_map": {"depth_px": depth_px, "convention": "OpenGL tangent space, "
                           "+x = +u, +y = +v (up), +z out of the skin; (n + 1) / 2"},
            "fields": [{"furrows": r.n_furrows, "random_start_furrows": r.random_furrows,
                        "seeded_furrows": r.seeded_furrows,
                        "segments": int(len(r.segments)), "seconds": r.seconds,
                        "carved_fraction": _carved_fraction(r)} for r in part.results],
            "furrows": sum(r.n_furrows for r in part.results),
            "timings_s": timings,
        }
        if cs.uv_seams:                 # a body split at its UV seams: |dh| across them
            record["uv_seams"] = cs.uv_seams
        if cs.first is not None:
            record["multipart"] = {
                "from_scene": scene.multipart.from_scene, "strip": scene.multipart.strip,
                "strip_source": scene.multipart.strip_source,
                "first_part_furrows": [r.n_furrows for r in cs.first.part.results],
                "first_part_timings_s": cs.first.timings,
                "shared_triangles": int(len(cs.transfer.tb)),
                "transferred_texels": cs.transfer.texels,
                "continued_furrows": [r.seeded_furrows for r in part.results],
                "seam": cs.seam,
            }
        timings["write_s"] = time.perf_counter() - t0
        timings["total_s"] = time.perf_counter() - t_all
        save_json(out.path("fine.json"), timings_apart(
            record, "timings_s", "fields[].seconds", "multipart.first_part_timings_s"))
    print(f"{scene.name}: {record['furrows']} furrows in {len(heights)} fields at "
          f"{p.size} x {p.size}" + (f" ({len(tiles)} UDIM tiles of {record['tile_size']})"
                                    if record["udim_tiles"] else "")
          + f" ({timings.get('carve_s', 0):.2f} s carving); "
          f"wrote {', '.join(out.written)} to {args.out}")
    if cs.seam:
        print(f"seam with {scene.multipart.from_scene}: mean |dh| {cs.seam['mean_abs']:.4f}, "
              f"95% {cs.seam['p95_abs']:.4f}, max {cs.seam['max_abs']:.4f} "
              f"over {cs.seam['n_points']} points of {cs.seam['triangles']} shared triangles")
    return 0
