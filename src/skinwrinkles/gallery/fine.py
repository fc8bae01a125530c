"""Gallery: fine-scale wrinkles (Figure 6) and the seam between hand and forearm (Section 5.4)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from skinwrinkles.gallery import Figure, Timing

__all__ = ["make", "surface_view"]

FIG6_CAPTION = ("Figure 6: Two height fields over the hand. Each represents the undulation of "
                "the skin surface due to the wrinkle furrows generated along two different "
                "direction fields.")
SEAM_CAPTION = ("Section 5.4 / Figure 17b: after wrinkles are generated over one body part, "
                "the direction field and the height field over the shared portion of the mesh "
                "are copied to the other body-part mesh; starting with this initial state, "
                "wrinkles are generated over the other body part.")


def _crop(img: np.ndarray, mask: np.ndarray, pad: int = 4) -> np.ndarray:
    rows = np.flatnonzero(mask.any(1))
    cols = np.flatnonzero(mask.any(0))
    if len(rows) == 0:
        return img
    r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, img.shape[0])
    c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, img.shape[1])
    return img[r0:r1, c0:c1]


def surface_view(parts, res: int = 700):
    """Draw parts' height images on their surfaces, seen along the parts' least-spread axis.

    Parameters
    ----------
    parts : list of (V, F, uv, height, wrap_u)
        Each part's mesh (mm), texture coordinates, (size, size) height image and
        seam flag; later parts are drawn over earlier ones.
    res : int
        Side of the image, pixels.

    Returns
    -------
    image : (res, res) float ndarray
        Heights, NaN where no part maps.
    which : (res, res) int ndarray
        The part drawn at each pixel (-1: none).
    """
    from skinwrinkles.texture.raster import corner_uv, rasterize, sample_image
    allV = np.concatenate([p[0] for p in parts])
    c = allV.mean(0)
    _, _, vt = np.linalg.svd(allV - c, full_matrices=False)
    axes = vt[:2].T
    xy = [(p[0] - c) @ axes for p in parts]
    lo = np.min([x.min(0) for x in xy], axis=0)
    hi = np.max([x.max(0) for x in xy], axis=0)
    span = (hi - lo).max() * 1.04
    mid = 0.5 * (lo + hi)
    img = np.full((res, res), np.nan)
    who = np.full((res, res), -1)
    for k, ((V, F, uv, h, wrap), p) in enumerate(zip(parts, xy)):
        view = (p - mid) / span + 0.5
        tri, bary = rasterize(view, F, res)
        sel = tri >= 0
        cuv = corner_uv(uv, F, wrap)[tri[sel]]
        pts = np.einsum("kc,kcd->kd", bary[sel], cuv)
        img[sel] = sample_image(h, pts, wrap)
        who[sel] = k
    return img, who


def make(out: Path, quick: bool) -> tuple[list[Figure], list[Timing]]:
    """The fine-scale figures (height images on the surfaces, the multipart seam) into ``out``.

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

    from skinwrinkles.wrinkles.furrows import carve_all
    from skinwrinkles.wrinkles.multipart import CarvedPart, seam_difference
    from skinwrinkles.session import Session
    from skinwrinkles.io.output import atomic_path
    from skinwrinkles.scene import load_scene

    out = Path(out)
    size = 256 if quick else 512
    figures: list[Figure] = []
    timings: list[Timing] = []

    # compiled kernels load (or compile) on first use: not part of the generation time
    carve_all(np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]]), np.array([[0, 1, 2]]),
              [np.array([[0.5, 0.0]] * 3)], 32)

    # ---- Figure 6: the two height fields over the hand, and their superimposition
    hand = load_scene("hand")
    t0 = time.perf_counter()
    cs = Session(hand, size=size).carved(size=size)
    wall = time.perf_counter() - t0
    part = cs.part
    mask = part.results[0].mask
    panels = [part.results[0].height, part.results[1].height, part.combined()]
    titles = ["(a) height field of field 1", "(b) height field of field 2",
              "superimposed (bump-mapped)"]
    fig, axs = plt.subplots(1, 3, figsize=(12, 5.2))
    for ax, img, title in zip(axs, panels, titles):
        ax.imshow(_crop(img, mask), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        ax.set_title(title)
        ax.axis("off")
    fig.suptitle(f"Fine-scale furrows over the hand, {size} x {size} texels "
                 f"({part.results[0].n_furrows} + {part.results[1].n_furrows} furrows)")
    fig.tight_layout()
    name6 = "fine_fig6.png"
    with atomic_path(out / name6) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    carve_s = cs.timings.get("carve_s", sum(r.seconds for r in part.results))
    per_field = ", ".join(f"{r.seconds:.3f}" for r in part.results)
    figures.append(Figure(key="6", file=name6, title="Two height fields over the hand and their sum",
                          paper_caption=FIG6_CAPTION,
                          note=f"{size} x {size}; both fields carved in {carve_s:.3f} s wall time "
                               f"(rasterising included; the fields in parallel threads, "
                               f"{per_field} s each); scene to heights {wall:.2f} s; "
                               f"texel {cs.texel_mm:.2f} mm; profile '{part.params.profile}'."))
    timings.append(Timing(what=f"fine-scale generation, both fields, {size} px",
                          value=round(carve_s, 3), unit="s",
                          paper="about 10 s"))

    # ---- the seam: forearm carved after the hand from their shared strip
    fore = load_scene("forearm")
    t0 = time.perf_counter()
    cf = Session(fore, size=size).carved(size=size)
    wall_f = time.perf_counter() - t0
    A, B = cf.first.part, cf.part
    s = cf.seam
    # the same forearm carved from scratch (no transfer): what a seam looks like
    alone = carve_all(B.uv, B.F, B.fields, size, seed=fore.seed, params=B.params, wrap_u=B.wrap_u)
    B0 = CarvedPart(V=B.V, F=B.F, uv=B.uv, wrap_u=B.wrap_u, base_ids=B.base_ids, fields=B.fields,
                    results=alone, params=B.params, strip=B.strip)
    s0 = seam_difference(A, B0, seed=fore.seed)
    res = 600 if quick else 1000
    pa = (A.V, A.F, A.uv, A.combined(), A.wrap_u)
    pb = (B.V, B.F, B.uv, B.combined(), B.wrap_u)
    pb0 = (B0.V, B0.F, B0.uv, B0.combined(), B0.wrap_u)
    hand_over, who = surface_view([pb, pa], res)
    fore_over, who2 = surface_view([pa, pb], res)
    alone_over, _ = surface_view([pb0, pa], res)
    alone_under, _ = surface_view([pa, pb0], res)
    strip = (who == 1) & (who2 == 1)            # where both parts map: the shared strip
    rows, cols = np.flatnonzero(strip.any(1)), np.flatnonzero(strip.any(0))
    if len(rows):
        pad = res // 12
        r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad, res)
        c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad, res)
    else:
        r0, r1, c0, c1 = 0, res, 0, res
    zoom = lambda img: img[r0:r1, c0:c1]  # noqa: E731
    fig, axs = plt.subplots(2, 3, figsize=(15, 9.5))
    show = [(hand_over, "hand over forearm (box: zoomed below)", "gray", False),
            (zoom(hand_over), "with transfer: hand drawn over the forearm", "gray", True),
            (zoom(fore_over), "with transfer: forearm drawn over the hand", "gray", True),
            (zoom(np.abs(hand_over - fore_over)), "with transfer: |difference|", "magma", True),
            (zoom(alone_over), "forearm carved alone: hand over it", "gray", True),
            (zoom(np.abs(alone_over - alone_under)), "forearm carved alone: |difference|",
             "magma", True)]
    for ax, (img, title, cmap, _z) in zip(axs.ravel(), show):
        bg = 1.0 if cmap == "gray" else 0.0
        ax.imshow(np.nan_to_num(img, nan=bg), cmap=cmap, vmin=0, vmax=1 if cmap == "gray" else 0.5,
                  interpolation="nearest")
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    axs[0, 0].add_patch(plt.Rectangle((c0, r0), c1 - c0, r1 - r0, fill=False, color="red", lw=1))
    fig.suptitle(f"Hand and forearm sharing a strip of {s['triangles']} triangles ({size} px maps): "
                 f"mean |dh| on the strip {s['mean_abs']:.3f} with the transfer, "
                 f"{s0['mean_abs']:.3f} without (mean furrow depth there {s['mean_depth']:.2f})")
    fig.tight_layout()
    names = "fine_seam.png"
    with atomic_path(out / names) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    figures.append(Figure(
        key="seam", file=names, title="Hand and forearm: heights across the shared strip",
        paper_caption=SEAM_CAPTION,
        note=(f"Height difference between the two parts' maps at {s['n_points']} random surface "
              f"points of the strip: mean {s['mean_abs']:.4f}, 95th percentile "
              f"{s['p95_abs']:.4f}, max {s['max_abs']:.4f} (heights in [0, 1]; mean "
              f"{s['mean_abs_at_second_part_edge']:.4f} next to the forearm's own edge, "
              f"{s['mean_abs_at_first_part_edge']:.4f} next to the hand's); carving the "
              f"forearm without the transfer gives mean {s0['mean_abs']:.4f}. "
              f"Forearm after hand: {wall_f:.2f} s.")))
    timings.append(Timing(what=f"fine-scale generation, forearm after hand (both parts), {size} px",
                          value=round(wall_f, 3), unit="s", paper=""))
    return figures, timings
