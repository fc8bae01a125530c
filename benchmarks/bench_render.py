"""Frames per second offscreen at 512 x 512: the whole frame (animation update + draw).

For the bundled hand and face scenes (as the scenes define them: refined
around their large wrinkles when they have any), per shading setting: the
paper's Phong (the default before the skin model), Lafortune with shadows, and
the skin model (``render.brdf = "skin"``) at each ``render.quality`` (fast,
default, high; high also with shadows); and, for comparison at the paper's
triangle counts, a synthetic domed grid of 34,000 and 20,000 triangles with
Phong and the default skin model. The settings of one scene are measured
interleaved, run by run, so that other work on the machine slows them alike:
the "x Phong" column (frame time over Phong's) is the figure to compare across
machines. Each row is the median over ``--runs`` runs
of the median frame time over ``--frames`` animated frames (the first frame
of each run, which compiles shaders, is left out); "best fps" is the fastest
single frame of all runs, which shows what the machine gives when the other
work on it pauses. The paper: hand 6.4 fps,
face 5.0 fps (Xeon 2 GHz, Wildcat II 5110, 512 x 512).

Run: ``.venv/bin/python benchmarks/bench_render.py [--frames 30] [--runs 3]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from skinwrinkles.render.camera import OrbitCamera
from skinwrinkles.session import render_scene
from skinwrinkles.render.renderer import RenderParams, Renderer, vertex_normals
from skinwrinkles.scene import load_scene
from skinwrinkles.render.skin_color import SkinColor
from skinwrinkles.viewer.model import ViewerModel

PAPER = {"hand": "6.4 fps (34,000 triangles)", "face": "5.0 fps (20,000 triangles)"}


def grid(triangles: int):
    n = int(round(np.sqrt(triangles / 2))) + 1
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    UV = np.c_[u.ravel(), v.ravel()]
    x, y = (UV[:, 0] - 0.5) * 100, (UV[:, 1] - 0.5) * 100
    z = 25 * np.exp(-(x ** 2 + y ** 2) / 40 ** 2)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return np.c_[x, y, z], np.r_[np.c_[a, b, d], np.c_[a, d, c]], UV


#: (label, [render] changes) per row of a scene, Phong first (the ratios' base)
SETTINGS = [
    ("Phong (the paper's; the default before)", {"brdf": "phong"}),
    ("Lafortune + shadows", {"brdf": "lafortune", "shadows": True}),
    ("skin, quality fast", {"brdf": "skin", "quality": "fast"}),
    ("skin, quality default", {"brdf": "skin", "quality": "default"}),
    ("skin, quality high", {"brdf": "skin", "quality": "high"}),
    ("skin, quality high + shadows", {"brdf": "skin", "quality": "high", "shadows": True}),
]


def bench_scene(name, rend, frames, runs, settings=SETTINGS):
    """Per setting: (info, medians in ms); the settings interleaved run by run."""
    import dataclasses
    scene = load_scene(name)
    model = ViewerModel(scene, background=False)
    base = dataclasses.replace(model.scene.render, size=512)
    rows = {label: [] for label, _ in settings}
    best = {label: [] for label, _ in settings}
    info = {}
    for _ in range(runs):
        for label, changes in settings:
            model.scene.render = dataclasses.replace(base, **changes)
            res = render_scene(model.scene, frames=frames, model=model, renderer=rend,
                               keep_images=False)
            rows[label].append(res.summary())
            best[label].append(min(a + b for a, b in zip(res.update_s[1:], res.draw_s[1:])))
            info = res.info
    out = {}
    for label, _ in settings:
        med = {k: statistics.median(r[k] for r in rows[label]) for k in
               ("median_frame_ms", "median_update_ms", "median_draw_ms")}
        med["best_frame_ms"] = 1000 * min(best[label])
        out[label] = med
    model.close()
    return info, out


def bench_grid(triangles, rend, frames, runs, **changes):
    V, F, UV = grid(triangles)
    S = 512
    j, i = np.mgrid[0:S, 0:S]
    h1 = np.where(((i + 0.6 * j) % 14) < 2.5, 0.5, 1.0)
    h2 = np.where(((i - 0.8 * j) % 19) < 2.0, 0.6, 1.0)
    rend.set_mesh(F, UV)
    rend.set_heights(h1, h2)
    p = RenderParams(size=512, elevation=25, azimuth=20, **changes)
    cam = OrbitCamera.from_params(p, V)
    meds, best = [], []
    for _ in range(runs):
        ts = []
        for k in range(frames + 1):
            t0 = time.perf_counter()
            Vk = V.copy()
            Vk[:, 2] *= 1.0 + 0.1 * np.sin(k / 5)       # a moving surface
            N = vertex_normals(Vk, F)
            s = np.full((len(V), 2), 0.2 * np.sin(k / 5))
            rend.update(Vk, N, s)
            rend.draw(p, cam, SkinColor())
            rend.read()
            ts.append(time.perf_counter() - t0)
        meds.append(statistics.median(ts[1:]))
        best.append(min(ts[1:]))
    return len(F), statistics.median(meds), min(best)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    import os
    rend = Renderer(size=512)
    print(f"GL renderer: {rend.gl_renderer()}; 512 x 512 image; {args.frames} frames x "
          f"{args.runs} runs; medians; {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f} (other work on the machine slows every row)")
    print(f"{'what':52s} {'triangles':>9s} {'fps':>7s} {'x Phong':>7s} {'update ms':>10s} "
          f"{'draw ms':>8s} {'best fps':>8s}  paper")
    for name in ("hand", "face"):
        info, out = bench_scene(name, rend, args.frames, args.runs)
        base = out[SETTINGS[0][0]]["median_frame_ms"]
        for k, (label, _) in enumerate(SETTINGS):
            med = out[label]
            fps = 1000.0 / med["median_frame_ms"]
            print(f"{'scene ' + name + ', ' + label:52s} {info['triangles']:9d} {fps:7.1f} "
                  f"{med['median_frame_ms'] / base:7.2f} "
                  f"{med['median_update_ms']:10.2f} {med['median_draw_ms']:8.2f} "
                  f"{1000.0 / med['best_frame_ms']:8.1f}  {PAPER[name] if k == 0 else ''}")
    for tri, what in ((34000, "hand"), (20000, "face")):
        base = None
        for label, changes in (("Phong", {"brdf": "phong"}), ("skin default", {"brdf": "skin"})):
            n, med, best = bench_grid(tri, rend, args.frames, args.runs, **changes)
            base = base or med
            print(f"{'synthetic grid at the paper ' + what + ' size, ' + label:52s} {n:9d} "
                  f"{1 / med:7.1f} {med / base:7.2f} {'':>10s} {1000 * med:8.2f} {1 / best:8.1f}"
                  f"  {PAPER[what] if label == 'Phong' else ''}")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
