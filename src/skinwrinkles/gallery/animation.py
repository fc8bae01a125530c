"""Gallery: amplitude modulation (Figure 10), shrinkage of the animated hand and face,
and the animated fine-scale wrinkles of Figure 15c/d.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from skinwrinkles.gallery import Figure, Timing

__all__ = ["make", "figure10"]

FIG10_CAPTION = "Figure 10: The amplitude modulation function."
FIG15_CAPTION = ("Figure 15: (a) The hand without wrinkles. (b) With wrinkles. (c)(d) Animated "
                 "fine-scale wrinkles.")
SHRINK_CAPTION = ("Section 7: shrinkage s is dependent on wrinkle directions, and varies for "
                  "different wrinkles even if it is measured at the same location. This "
                  "realizes anisotropic wrinkle response to skin surface deformation.")


def _save(fig, out: Path, name: str) -> str:
    import matplotlib.pyplot as plt

    from skinwrinkles.io.output import atomic_path
    with atomic_path(out / name) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return name


def figure10(out: Path) -> Figure:
    """M(s) for r = 0, 0.25, 0.5 and 1, from :func:`~skinwrinkles.dynamics.modulation.modulation`.

    Parameters
    ----------
    out : Path
        The demo's staging folder.

    Returns
    -------
    Figure
        The paper's Figure 10.
    """
    import matplotlib.pyplot as plt

    from skinwrinkles.dynamics.modulation import modulation
    s = np.linspace(-1.0, 1.0, 801)
    fig, ax = plt.subplots(figsize=(5.6, 4.2))
    for r in (0.0, 0.25, 0.5, 1.0):
        ax.plot(s, modulation(s, r), label=f"r = {r:g}")
    ax.axvline(0, color="0.7", lw=0.8)
    ax.set_xlabel("shrinkage s")
    ax.set_ylabel("M(s)")
    ax.set_ylim(-0.02, 1.05)
    ax.legend(loc="upper left")
    ax.set_title("Amplitude modulation M(s) (Eq. 5, reconstructed)")
    fig.tight_layout()
    name = _save(fig, out, "animation_fig10.png")
    return Figure(key="10", file=name, title="The amplitude modulation function M(s)",
                  paper_caption=FIG10_CAPTION,
                  note="The paper's Equation 5 was lost; this is the reconstruction "
                       "M = r + (1 - r) s for s >= 0, r exp((1 - r) s / r) for s < 0: C1 at 0, "
                       "M(0) = r, M(1) = 1, growing, and 0 for s < 0 when r = 0.")


def _crop(img: np.ndarray, pad: int = 4) -> np.ndarray:
    m = ~np.isnan(img if img.ndim == 2 else img[..., 0])
    rows, cols = np.flatnonzero(m.any(1)), np.flatnonzero(m.any(0))
    if len(rows) == 0:
        return img
    return img[max(rows[0] - pad, 0):rows[-1] + pad + 1, max(cols[0] - pad, 0):cols[-1] + pad + 1]


def _s_image(uv, F, s, size, wrap_u):
    from skinwrinkles.dynamics.shrinkage import shrinkage_map
    return shrinkage_map(uv, F, s, size, wrap_u)


def _show_s(ax, img, title):
    im = ax.imshow(_crop(img), cmap="RdBu_r", vmin=-0.5, vmax=0.5, interpolation="nearest")
    ax.set_title(title, fontsize=10)
    ax.axis("off")
    return im


def make(out: Path, quick: bool) -> tuple[list[Figure], list[Timing]]:
    """The animation figures (Figure 10, posed frames and their shrinkage) into ``out``.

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
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from skinwrinkles.motion.animation import sample
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session import Session, with_preset
    out = Path(out)
    size = 256 if quick else 512
    figures: list[Figure] = [figure10(out)]
    timings: list[Timing] = []

    # ---- the hand in a fist: shrinkage of both fields, and the modulated heights
    hand = with_preset(load_scene("hand"), "fist")
    t0 = time.perf_counter()
    anim = Session(hand, size=size).prepare()
    prep = time.perf_counter() - t0
    mid = 0.5 * (anim.keys[0].time + anim.keys[-1].time)
    Vf = anim.rig(sample(anim.keys, mid))
    up = anim.updater
    st = up.update(Vf)
    # time the whole per-frame update (deformation included) over a few frames
    times = np.linspace(anim.keys[0].time, anim.keys[-1].time, 12 if quick else 40)
    per = []
    for t in times:
        t1 = time.perf_counter()
        up.update(anim.deformed(float(t)))
        per.append(time.perf_counter() - t1)
    frame_ms = 1000 * float(np.median(per))
    n_tri = len(anim.F)
    if anim.fields:
        fig, axs = plt.subplots(1, len(anim.fields), figsize=(5.2 * len(anim.fields), 5.4))
        axs = np.atleast_1d(axs)
        for k, ax in enumerate(axs):
            img = _s_image(anim.UV, anim.F, st.s_fine[k], size, anim.wrap_u)
            im = _show_s(ax, img, f"field {k + 1}: s across its wrinkles")
        fig.colorbar(im, ax=list(axs), shrink=0.7, label="s (blue: stretched, red: shrunk)")
        fig.suptitle("The hand in a fist: shrinkage per wrinkle direction")
        name = _save(fig, out, "animation_hand_shrinkage.png")
        med = [float(np.median(st.s_fine[k])) for k in range(len(anim.fields))]
        figures.append(Figure(key="shrinkage-hand", file=name,
                              title="Shrinkage of the two fine fields, hand in a fist",
                              paper_caption=SHRINK_CAPTION,
                              note=f"{len(anim.V):,} vertices, {n_tri:,} triangles; median s "
                                   + ", ".join(f"{m:+.3f}" for m in med)
                                   + "; the two fields differ where their directions do."))
    hm = anim.height_modulator()
    if hm is not None:
        r = anim.r_fine
        rest = hm(np.zeros_like(st.s_fine), r)
        fist = hm(st.s_fine, r)
        diff = fist - rest
        mask = hm.inside
        fig, axs = plt.subplots(1, 3, figsize=(15, 5.4))
        for ax, img, title, kw in (
                (axs[0], rest, "(c) rest: heights x M(0) = r", dict(cmap="gray", vmin=0.4, vmax=1)),
                (axs[1], fist, "(d) fist: heights x M(s)", dict(cmap="gray", vmin=0.4, vmax=1)),
                (axs[2], diff, "fist - rest (red: fainter, blue: deeper)",
                 dict(cmap="RdBu_r", vmin=-0.08, vmax=0.08))):
            show = np.where(mask, img, np.nan)
            ax.imshow(_crop(show), interpolation="nearest", **kw)
            ax.set_title(title, fontsize=10)
            ax.axis("off")
        fig.suptitle("Animated fine-scale wrinkles: modulated, superimposed height fields")
        name = _save(fig, out, "animation_fig15cd.png")
        figures.append(Figure(key="15cd", file=name,
                              title="Fine-scale wrinkles of the hand at rest and in a fist",
                              paper_caption=FIG15_CAPTION,
                              note="Wrinkles running across the stretched knuckles fade; those "
                                   "running along the fingers keep their depth. r_fine = "
                                   f"{r:g}; {size} x {size}."))
    timings.append(Timing(what=f"per-frame update, refined hand ({n_tri:,} triangles: "
                               "skinning, shrinkage, modulation, displacement, normals)",
                          value=round(frame_ms, 3), unit="ms",
                          paper="156 ms whole frame incl. rendering (34,000 triangles)"))
    timings.append(Timing(what="hand: preparing the animation (map, fields, carving, "
                               "refinement, rig)", value=round(prep, 2), unit="s"))

    # ---- the face raising its brows (Waters' frontalis): s on the forehead
    face = with_preset(load_scene("face"), "brow_raise")
    try:
        fa = Session(face, carve=False).prepare(heights=False)
        uv, F, V, wrap = fa.UV, fa.F, fa.V, fa.wrap_u
        Vd = fa.rig(sample(fa.keys, 0.5 * (fa.keys[0].time + fa.keys[-1].time)))
        note_map = "the scene's texture space"
    except Exception as e:  # the face's map may not be set up: use a front projection
        from skinwrinkles.motion.animation import rig_of
        from skinwrinkles.mesh.parts import load_part
        p = load_part("face")
        V, F, wrap = p.V, p.F, False
        xy = V[:, :2]
        uv = (xy - xy.min(0)) / (xy.max(0) - xy.min(0)).max()
        rig = rig_of(face.animation, p)
        keys = rig.keyframes(face.animation)
        Vd = rig(sample(keys, 0.5 * (keys[0].time + keys[-1].time)))
        note_map = f"a front projection ({type(e).__name__} with the scene's map)"
    from skinwrinkles.dynamics.shrinkage import shrinkage, texture_direction
    s_h = shrinkage(uv, F, V, Vd, texture_direction(V, F, uv, [1.0, 0.0, 0.0], wrap), wrap)
    s_v = shrinkage(uv, F, V, Vd, texture_direction(V, F, uv, [0.0, 1.0, 0.0], wrap), wrap)
    fig, axs = plt.subplots(1, 2, figsize=(10.4, 5.4))
    im = _show_s(axs[0], _s_image(uv, F, s_h, size, wrap), "horizontal wrinkles")
    _show_s(axs[1], _s_image(uv, F, s_v, size, wrap), "vertical wrinkles")
    fig.colorbar(im, ax=list(axs), shrink=0.7, label="s")
    fig.suptitle("Raising the brows (frontalis, Waters' model): shrinkage")
    name = _save(fig, out, "animation_brow_raise.png")
    fh = None
    try:
        from skinwrinkles.mesh.parts import load_part
        g = load_part("face").groups.get("forehead")
        fh = g if g is not None and len(V) == len(load_part("face").V) else None
    except Exception:
        fh = None
    extra = ""
    if fh is not None:
        extra = (f"; forehead: median s {np.median(s_h[fh]):+.3f} for horizontal wrinkles, "
                 f"{np.median(s_v[fh]):+.3f} for vertical ones")
    figures.append(Figure(key="shrinkage-face", file=name,
                          title="Shrinkage on the face raising its brows",
                          paper_caption="Section 7 / Figure 16: expressive wrinkles deepen "
                                        "where the skin shrinks across them.",
                          note=f"texture space: {note_map}{extra}."))
    return figures, timings
