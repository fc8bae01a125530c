"""Gallery topic ``render``: the paper's rendered results (Figures 13 to 17) and frame rates.

Every picture is an offscreen render (:mod:`skinwrinkles.render.renderer`) of a
bundled scene, built by :class:`skinwrinkles.viewer.model.ViewerModel` (the
same model the viewer and ``skinwrinkles render`` use), with the camera and
the few settings each figure needs set here in code:

- 15a/b: the hand without wrinkles (the unrefined mesh, no bump mapping) and
  with them (fine-scale bump mapping, large wrinkles at the finger joints, r = 1);
- 15c/d: the hand curling into a fist, bump mapping exaggerated (x 3, as the
  paper does), half way and at the fist;
- 16a-d: four facial expressions with four skin colours (Equation 6); 16c/d
  with the Lafortune BRDF and the skin lobes (see ``renderer.SKIN_LOBES``);
- 13 and 14: the aged hand and face scenes at rest;
- 17a: the foot; 17b: the hand with the arm; both "with other objects and
  shadows" as the paper has them: a wall behind the part receives its shadow.

Timings: frames per second of the whole frame (animation update + draw +
read-back) at 512 x 512 for the hand and the face, beside the paper's 6.4 and 5.0.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from skinwrinkles.gallery import Figure, Timing

__all__ = ["make", "VIEWS"]

#: camera per scene: azimuth, elevation, roll (degrees)
VIEWS = {
    "hand": (74.8, 35.9, 170.0),       # along the back of the hand's normal, fingers up
    "hand_aged": (74.8, 35.9, 170.0),
    "hand_arm": (74.8, 30.0, 165.0),
    "face": (15.0, 5.0, 0.0),
    "face_aged": (15.0, 5.0, 0.0),
    "foot": (30.0, 50.0, 0.0),
}

#: a light from the upper right, lower than the default, so that Figure 17b's shadows show
SIDE_LIGHT = (0.75, 0.45, 0.5)

EXPRESSIONS = [  # (figure, preset, skin preset, brdf)
    ("16a", "brow_raise", "light", "phong"),
    ("16b", "frown", "dark", "phong"),
    ("16c", "smile", "medium", "lafortune"),
    ("16d", "surprise", "olive", "lafortune"),
]


def _model(name: str, texture_size: int | None, **mapping_fix):
    from skinwrinkles.scene import load_scene
    from skinwrinkles.viewer.model import ViewerModel
    scene = load_scene(name)
    if mapping_fix:
        scene.mapping = dataclasses.replace(scene.mapping, **mapping_fix)
    return ViewerModel(scene, texture_size=texture_size, background=False)


def _view(model, name: str, size: int, samples: int, **changes) -> None:
    """The figure's camera, size and anti-aliasing (``samples`` per pixel) on ``model``,
    and the paper's shading (Phong, Section 8) unless ``changes`` say otherwise: these
    are the paper's figures (the skin model, ``render.brdf = "skin"``, is shown by
    ``tools/shading_images.py``)."""
    az, el, roll = VIEWS.get(name, (0.0, 0.0, 0.0))
    model.set_render(size=size, azimuth=az, elevation=el, roll=roll, samples=samples,
                     **{"brdf": "phong", **changes})


def _shot(model, rend, out: Path, file: str, t: float = 0.0) -> np.ndarray:
    from skinwrinkles.io.output import save_png8
    from skinwrinkles.session import render_scene
    res = render_scene(model.scene, times=[t], model=model, renderer=rend)
    save_png8(out / file, res.images[0])
    return res.images[0]


def _fps(model, rend, frames: int) -> tuple[float, dict]:
    from skinwrinkles.session import render_scene
    model.set_render(samples=0, size=512)   # as the paper: 512 x 512, no anti-aliasing
    res = render_scene(model.scene, frames=frames, model=model, renderer=rend, keep_images=False)
    s = res.summary()
    return float(s["fps"] or 0.0), {**s, "triangles": res.info["triangles"]}


def _hand_arm_from_hand(rend, folder: Path, size: int, aa: int, tex, why: str) -> Figure:
    """Figure 17b when the hand_arm scene cannot be mapped: the closed hand-and-arm
    part at rest, with the hand scene's fine wrinkles carried over to the vertices
    the two parts share (MakeHuman base ids) and shadows."""
    from skinwrinkles.io.output import save_png8
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.render.renderer import render_offscreen
    hand = _model("hand", tex)
    try:
        arm = load_part("hand_arm")
        ids = {int(b): i for i, b in enumerate(hand.body.part.base_ids)}
        uv = np.full((len(arm.V), 2), -0.02)          # off the map: clamps to flat skin
        shared = 0
        for j, b in enumerate(arm.base_ids):
            i = ids.get(int(b))
            if i is not None:
                uv[j] = hand.uv0[i]
                shared += 1
        az, el, roll = VIEWS["hand_arm"]
        p = dataclasses.replace(hand.scene.render, size=size, azimuth=az, elevation=el,
                                roll=roll, shadows=True, backdrop=True,
                                light_dir=list(SIDE_LIGHT), samples=aa, brdf="phong")
        h = hand.heights
        img = render_offscreen(arm.V, arm.F, uv, h[0], h[1] if len(h) > 1 else None,
                               params=p, skin=hand.scene.skin, renderer=rend,
                               r=float(getattr(hand.scene.fine, "r_fine", 0.5)))
        save_png8(folder / "fig17b_hand_arm_shadows.png", img)
        return Figure("17b", "render/fig17b_hand_arm_shadows.png",
                      "the hand with the arm at rest, with a wall behind it and shadows "
                      "(shadow map, 3 x 3 PCF); fine wrinkles on the hand", "Figure 17: (b) The hand with the arm.",
                      note=f"the hand_arm scene could not be mapped ({why}); the hand scene's "
                           f"height fields were carried to the {shared} vertices the parts share")
    finally:
        hand.close()


def make(out: Path, quick: bool) -> tuple[list[Figure], list[Timing]]:
    """Write the rendered figures into ``out/render/`` and measure the frame rates.

    Parameters
    ----------
    out : Path
        The demo's staging folder.
    quick : bool
        Fewer, smaller figures (``skinwrinkles demo --quick``).

    Returns
    -------
    figures : list of Figure
        The pictures written.
    timings : list of Timing
        This run's timings beside the paper's.
    """
    from skinwrinkles.core.errors import SkinwrinklesError
    from skinwrinkles.io.output import save_png8
    from skinwrinkles.render.renderer import Renderer, render_offscreen
    from skinwrinkles.render.skin_color import preset

    out = Path(out)
    folder = out / "render"
    folder.mkdir(parents=True, exist_ok=True)
    size = 256 if quick else 512
    tex = 256 if quick else None          # None: the scene's fine.size (512)
    frames = 6 if quick else 24
    aa = 0 if quick else 4                # anti-aliasing of the pictures; timings use none
    figs: list[Figure] = []
    tims: list[Timing] = []
    rend = Renderer(size=size)

    def rel(name: str) -> str:
        return f"render/{name}"

    try:
        # ------------------------------------------------------------ Figure 15
        hand = _model("hand", tex)
        try:
            _view(hand, "hand", size, aa)
            base = hand.scene.render
            # (a) without wrinkles: the part's own mesh, no bump mapping, no large wrinkles
            cam_from = dataclasses.replace(base, bump_enabled=False)
            img = render_offscreen(hand.body.V, hand.body.F, None, params=cam_from,
                                   skin=hand.scene.skin, renderer=rend)
            save_png8(folder / "fig15a_hand_without_wrinkles.png", img)
            figs.append(Figure("15a", rel("fig15a_hand_without_wrinkles.png"),
                               f"the bundled hand without wrinkles ({len(hand.body.F)} triangles)",
                               "Figure 15: (a) The hand without wrinkles."))
            _shot(hand, rend, folder, "fig15b_hand_with_wrinkles.png")
            nw = len(hand.scene.large.wrinkles)
            figs.append(Figure("15b", rel("fig15b_hand_with_wrinkles.png"),
                               f"with wrinkles: fine-scale bump mapping and {nw} large wrinkles "
                               f"(refined to {len(hand.F)} triangles)",
                               "Figure 15: (b) With wrinkles.",
                               note=f"bump {base.bump} mm, r_fine "
                                    f"{getattr(hand.scene.fine, 'r_fine', 0.5)}"))
            # (c)(d) animated, bumps exaggerated
            hand.set_animation(preset="fist")
            hand.set_render(bump=3.0 * base.bump)
            T = float(hand.duration)
            for key, t, what in (("15c", 0.25 * T, "half way into a fist"),
                                 ("15d", 0.5 * T, "the fist")):
                f = f"fig{key}_hand_animated.png"
                _shot(hand, rend, folder, f, t)
                figs.append(Figure(key, rel(f), f"animated: {what} (t = {t:.2f} s), bump x 3; "
                                                "the fine wrinkles are modulated by shrinkage",
                                   "Figure 15: (c)(d) Animated fine-scale wrinkles."))
            # frame rate of the hand (the fist, normal bump)
            hand.set_render(bump=base.bump, size=512)
            fps, s = _fps(hand, rend, frames)
            tims.append(Timing(f"render hand, 512 x 512, {s['triangles']} triangles "
                               f"(update {s['median_update_ms']:.1f} ms + draw "
                               f"{s['median_draw_ms']:.1f} ms)", fps, "fps",
                               "6.4 fps (34,000 triangles)"))
        finally:
            hand.close()

        # ------------------------------------------------------------ Figure 16
        face = _model("face", tex)
        try:
            _view(face, "face", size, aa)
            for key, expr, skin, brdf in EXPRESSIONS:
                note = f"{len(face.F)} triangles"
                try:
                    face.set_animation(preset=expr)
                    t = 0.5 * float(face.duration)     # the presets peak half way
                except SkinwrinklesError as e:  # an expression this build's rig lacks
                    t, note = 0.0, f"{expr} is not available here ({e.problem}): rest pose"
                sc = preset(skin)
                face.set_skin(melanin=sc.melanin, hemoglobin=sc.hemoglobin)
                face.set_render(brdf=brdf)
                f = f"fig{key}_face_{expr}.png"
                _shot(face, rend, folder, f, t)
                figs.append(Figure(key, rel(f),
                                   f"{expr.replace('_', ' ')}, {skin} skin (melanin "
                                   f"{sc.melanin}, hemoglobin {sc.hemoglobin}), "
                                   f"{'Lafortune BRDF with skin lobes' if brdf == 'lafortune' else 'Phong'}",
                                   "Figure 16: Various facial expressions with various skin "
                                   "colors.", note=note))
            face.set_render(brdf="phong", size=512)
            fps, s = _fps(face, rend, frames)   # animating the last expression
            tims.append(Timing(f"render face, 512 x 512, {s['triangles']} triangles "
                               f"(update {s['median_update_ms']:.1f} ms + draw "
                               f"{s['median_draw_ms']:.1f} ms)", fps, "fps",
                               "5.0 fps (20,000 triangles)"))
        finally:
            face.close()

        # ------------------------------------------------------ Figures 13, 14
        for key, name, caption in (("13", "hand_aged", "Figure 13: The aged skin on the hand."),
                                   ("14", "face_aged", "Figure 14: The aged skin on the face.")):
            m = _model(name, tex)
            try:
                _view(m, name, size, aa)
                f = f"fig{key}_{name}.png"
                _shot(m, rend, folder, f)
                figs.append(Figure(key, rel(f), f"the {name.replace('_', ' ')} scene at rest: "
                                                "deeper fine wrinkles, large wrinkles with r = 1",
                                   caption, note=f"{len(m.F)} triangles"))
            finally:
                m.close()

        # ------------------------------------------------------------ Figure 17
        foot = _model("foot", tex)
        try:
            _view(foot, "foot", size, aa, shadows=True, backdrop=True,
                  light_dir=list(SIDE_LIGHT))
            _shot(foot, rend, folder, "fig17a_foot.png")
            figs.append(Figure("17a", rel("fig17a_foot.png"),
                               "the foot, with a wall behind it and shadows",
                               "Figure 17: (a) The foot.", note=f"{len(foot.F)} triangles"))
        finally:
            foot.close()
        from skinwrinkles.core.errors import MappingError
        try:
            arm = _model("hand_arm", tex)
        except MappingError as e:  # a closed part: its scene cannot be mapped (yet)
            arm = None
            arm_error = e.problem
        if arm is not None:
            try:
                _view(arm, "hand_arm", size, aa, shadows=True, backdrop=True,
                      light_dir=list(SIDE_LIGHT))
                _shot(arm, rend, folder, "fig17b_hand_arm_shadows.png")
                figs.append(Figure("17b", rel("fig17b_hand_arm_shadows.png"),
                                   "the hand with the arm, with a wall behind it and shadows "
                               "(shadow map, 3 x 3 PCF)",
                                   "Figure 17: (b) The hand with the arm.",
                                   note=f"{len(arm.F)} triangles"))
            finally:
                arm.close()
        else:
            figs.append(_hand_arm_from_hand(rend, folder, size, aa, tex, arm_error))
    finally:
        rend.release()
    return figs, tims
