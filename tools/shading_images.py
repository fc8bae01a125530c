"""Pictures of the skin model against the paper's Phong, for docs/images/.

Writes, for the bundled hand and face at the same animation frame (the hand
half-way into its fist, the face at the peak of its first expression):

- ``shading_<scene>.png``: Phong (the paper's; the default before the skin
  model), then the skin model at quality fast, default and high, side by side;
- ``shading_closeup.png``: a close-up of the hand's finger joints under grazing
  light, Phong beside the skin model (default): the crease darkening (the fine
  furrows' cavity and the large wrinkles' occlusion) is what differs.

Run: ``.venv/bin/python tools/shading_images.py [--out docs/images] [--size 384]``
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from skinwrinkles.gallery.render import VIEWS
from skinwrinkles.io.output import save_png8
from skinwrinkles.render.renderer import Renderer, concavity
from skinwrinkles.scene import load_scene
from skinwrinkles.session import render_scene
from skinwrinkles.viewer.model import ViewerModel

SETTINGS = [("Phong (paper)", {"brdf": "phong"}),
            ("skin fast", {"brdf": "skin", "quality": "fast"}),
            ("skin default", {"brdf": "skin", "quality": "default"}),
            ("skin high", {"brdf": "skin", "quality": "high"})]


def label(img: np.ndarray, text: str) -> np.ndarray:
    """The image with ``text`` in its upper left corner."""
    from PIL import Image, ImageDraw
    im = Image.fromarray(img)
    ImageDraw.Draw(im).text((6, 4), text, fill=(235, 235, 235))
    return np.asarray(im)


def shots(model, rend, t: float, settings, **view) -> list[np.ndarray]:
    base = model.scene.render
    out = []
    for name, changes in settings:
        model.scene.render = dataclasses.replace(base, **view, **changes)
        out.append(label(render_scene(model.scene, times=[t], model=model,
                                      renderer=rend).images[0], name))
    model.scene.render = base
    return out


def joint_target(model, t: float) -> np.ndarray:
    """A point among the hand's finger-joint creases: the vertex with the most
    strongly concave neighbours within 4 mm (the large wrinkles' grooves)."""
    from scipy.spatial import cKDTree
    fr = model.frame_at(t)
    c = concavity(fr.V, model.F, fr.N)
    idx = np.flatnonzero(c > 0.5)
    tree = cKDTree(fr.V[idx])
    counts = np.array([len(n) for n in tree.query_ball_point(fr.V[idx], 4.0)])
    return fr.V[idx[int(np.argmax(counts))]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs/images")
    ap.add_argument("--size", type=int, default=384)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rend = Renderer(size=args.size)
    for name in ("hand", "face"):
        model = ViewerModel(load_scene(name), background=False)
        az, el, roll = VIEWS[name]
        t = float(model.times(5)[2]) if model.animated else 0.0
        view = dict(size=args.size, azimuth=az, elevation=el, roll=roll, samples=4)
        imgs = shots(model, rend, t, SETTINGS, **view)
        save_png8(out / f"shading_{name}.png", np.concatenate(imgs, axis=1))
        if name == "hand":
            target = joint_target(model, t)
            close = dict(view, target=[float(x) for x in target], distance=120.0,
                         light_dir=[0.9, 0.35, 0.12])
            imgs = shots(model, rend, t, [SETTINGS[0], SETTINGS[2]], **close)
            save_png8(out / "shading_closeup.png", np.concatenate(imgs, axis=1))
        model.close()
    rend.release()


if __name__ == "__main__":
    main()
