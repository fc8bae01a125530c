"""Figures 11 and 12: the forehead compared with a scan, on ICT-FaceKit's brow raise.

Figure 11 is the neutral forehead (the unwrinkled scan), 12a the brow-raise
shape (the wrinkled scan), 12b the large-scale wrinkles generated over the
smoothly animated neutral forehead; heat maps show the distance from the
scan's vertices to the generated surface without wrinkles, with the
hand-placed ones and with the fitted ones, and the ripple field shows where
the target's furrows are, with the wrinkle curves drawn over it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np

from skinwrinkles.gallery import Figure, Timing

__all__ = ["make", "shaded_view", "ripple_view", "notes", "write_figures"]

CAPTION_11 = "Figure 11: A digitized forehead with no wrinkles."
CAPTION_12A = "Figure 12: (a) A digitized forehead with wrinkles."
CAPTION_12B = "Figure 12: (b) Generated wrinkles over the mesh shown in Figure 11."


def shaded_view(path: Path, V: np.ndarray, F: np.ndarray, title: str = "",
                light=(0.0, 0.85, 0.5)) -> Path:
    """A front view (along -z) of a mesh, Gouraud-shaded by a light from above.

    The grazing light from above brings out horizontal furrows.

    Parameters
    ----------
    path : Path
        The PNG to write.
    V : (n, 3) float ndarray
        Vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    title : str
        Caption drawn above.
    light : (3,) sequence of float
        Direction toward the light.

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from skinwrinkles.wrinkles.large_scale import vertex_normals
    from skinwrinkles.io.output import atomic_path
    N = vertex_normals(V, F)
    lv = np.asarray(light, float) / np.linalg.norm(light)
    I = 0.15 + 0.85 * np.clip(N @ lv, 0.0, 1.0)
    fig, ax = plt.subplots(figsize=(7, 4.6), dpi=110)
    ax.tripcolor(V[:, 0], V[:, 1], F, I, shading="gouraud", cmap="gray", vmin=0, vmax=1)
    ax.set_aspect("equal")
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def ripple_view(path: Path, fh, curves: dict, title: str = "") -> Path:
    """The target's ripple field in texture space (red: furrows) with wrinkle curves.

    Parameters
    ----------
    path : Path
        The PNG to write.
    fh : Forehead
        The experiment's data (its ripples ``r``, mm).
    curves : dict of str to list of Wrinkle
        Label -> wrinkles whose curves are drawn.
    title : str
        Caption drawn above.

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from skinwrinkles.wrinkles.large_scale import bezier_points
    from skinwrinkles.io.output import atomic_path
    lim = float(np.percentile(np.abs(fh.r[fh.mask]), 98)) or 0.1
    fig, ax = plt.subplots(figsize=(8, 5), dpi=110)
    tc = ax.tripcolor(fh.UV[:, 0], fh.UV[:, 1], fh.F, fh.r, shading="gouraud", cmap="RdBu",
                      vmin=-lim, vmax=lim)
    styles = ["k-", "g--", "m-.", "c:"]
    t = np.linspace(0, 1, 60)
    for k, (label, ws) in enumerate(curves.items()):
        for j, w in enumerate(ws):
            P = bezier_points(np.asarray(w.control, float), t)
            ax.plot(P[:, 0], P[:, 1], styles[k % len(styles)], lw=1.4,
                    label=label if j == 0 else None)
    ymin = fh.UV[fh.mask, 1].min()
    ax.axhline(ymin, color="0.5", lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("u")
    ax.set_ylabel("v")
    fig.colorbar(tc, ax=ax, fraction=0.03, label="ripple along the normal (mm)")
    if curves:
        ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def _best_fit(summary: dict) -> str | None:
    fits = [k for k in summary["distances"] if k.startswith("fit") and not k.endswith("refined")]
    if not fits:
        return None
    return min(fits, key=lambda k: summary["distances"][k]["forehead"]["both"]["mean"])


def notes(summary: dict) -> dict[str, str]:
    """One line per result, mm, beside the paper's 0.5 mm for 5 mm deep wrinkles.

    Parameters
    ----------
    summary : dict
        The experiment's summary (``ExperimentResult.summary``).

    Returns
    -------
    dict of str to str
        Result name -> its note.
    """
    d = summary["distances"]
    depth = summary["target"]["ripple_depth_mm"]

    def m(k):
        s = d[k]["forehead"]
        return (f"{s['both']['mean']:.3f} mm (scan -> generated {s['b_to_a']['mean']:.3f}, "
                f"generated -> scan {s['a_to_b']['mean']:.3f})")

    paper = (f"paper: {summary['paper']['mean_distance_mm']} mm mean distance for wrinkles about "
             f"{summary['paper']['wrinkle_depth_mm']:.0f} mm deep")
    ripple = (f"the target's ripples are {depth['p95_p5']:.2f} mm deep (95th-5th percentile "
              f"along the normal; full range {depth['max_min']:.2f} mm) on a smooth motion of up to "
              f"{summary['target']['motion_forehead_max_mm']:.1f} mm over the forehead")
    out = {"ripple": ripple + "; " + paper,
           "neutral": f"neutral (not animated) to target: {m('neutral')}",
           "smooth": f"animated by the smooth motion, no wrinkles: {m('smooth')}",
           "hand": f"with the hand-placed wrinkles: {m('hand')}"}
    best = _best_fit(summary)
    if best:
        out["fit"] = (f"with {best[3:]} fitted wrinkles: {m(best)}; fits of "
                      + ", ".join(f"N={k[3:]}: {d[k]['forehead']['both']['mean']:.3f}"
                                  for k in d if k.startswith("fit") and not k.endswith("refined")))
    if "hand_paper_depth" in d:
        out["paper_depth"] = (f"the hand-placed curves at the paper's depth (5 mm): "
                              f"{m('hand_paper_depth')}")
    return out


def write_figures(path: Callable[[str], Path], res) -> list[Figure]:
    """Write the experiment's pictures through ``path(name)``.

    Parameters
    ----------
    path : callable
        Gives where to write each file name (``OutputDir.path``).
    res : ExperimentResult
        The experiment's result.

    Returns
    -------
    list of Figure
        The pictures written.
    """
    from skinwrinkles.experiments.compare import heat_map, vertex_to_surface
    fh, summary = res.forehead, res.summary
    nt = notes(summary)
    figs = []
    shaded_view(path("forehead_fig11_neutral.png"), fh.V, fh.F,
                "ICT-FaceKit neutral forehead (the unwrinkled scan)")
    figs.append(Figure("11", "forehead_fig11_neutral.png", "Neutral forehead (ICT-FaceKit)",
                       CAPTION_11, f"{len(fh.V)} vertices, median edge "
                       f"{summary['mesh']['median_edge_mm']:.1f} mm"))
    shaded_view(path("forehead_fig12a_target.png"), fh.target, fh.F,
                "ICT-FaceKit brow raise (browInnerUp + browOuterUp, L and R)")
    figs.append(Figure("12a", "forehead_fig12a_target.png", "Brow-raise scan (the target)",
                       CAPTION_12A, nt["ripple"]))
    Vh, Fh, _ = res.meshes.get("hand_refined", res.meshes["hand"])
    shaded_view(path("forehead_fig12b_hand.png"), Vh, Fh,
                "hand-placed wrinkles over the smoothly animated neutral forehead")
    figs.append(Figure("12b", "forehead_fig12b_hand.png", "Generated: hand-placed wrinkles",
                       CAPTION_12B, nt["hand"]))
    best = _best_fit(summary)
    if best:
        Vf, Ff, _ = res.meshes.get(f"{best}_refined", res.meshes[best])
        shaded_view(path("forehead_fig12b_fit.png"), Vf, Ff,
                    f"{best[3:]} fitted wrinkles over the smoothly animated neutral forehead")
        figs.append(Figure("12b-fit", "forehead_fig12b_fit.png",
                           f"Generated: {best[3:]} wrinkles fitted to the scan", CAPTION_12B,
                           nt["fit"]))
    curves = {"by hand": res.hand}
    if best:
        curves[f"fitted, N = {best[3:]}"] = res.fits[int(best[3:])]
    ripple_view(path("forehead_ripples.png"), fh, curves,
                f"ripples of the brow raise (low-pass cut-off {fh.cutoff:g} mm) and the wrinkles")
    figs.append(Figure("forehead-ripples", "forehead_ripples.png",
                       "The target's ripples in texture space, with the wrinkle curves", "",
                       nt["ripple"]))
    # heat maps on the scan: distance of its vertices to each generated surface
    T = fh.target
    heats = [("smooth", "no wrinkles", nt["smooth"]), ("hand", "hand-placed wrinkles", nt["hand"])]
    if best:
        heats.append((best, f"{best[3:]} fitted wrinkles", nt["fit"]))
    # colour scale from the measured forehead (the brows' edge below it moves far more)
    d0 = vertex_to_surface(T, *res.meshes["smooth"][:2])
    vmax = max(float(np.percentile(d0[fh.mask], 99)), 0.05)
    for key, label, note in heats:
        Vg, Fg, _ = res.meshes[key]
        d = vertex_to_surface(T, Vg, Fg)
        name = f"forehead_heat_{key}.png"
        heat_map(path(name), T, fh.F, d, vmax=vmax, view=np.array([0.0, 0.0, 1.0]),
                 title=f"scan -> generated ({label})")
        figs.append(Figure(f"heat-{key}", name, f"Distance from the scan, {label}", "", note))
    return figs


def make(out: Path, quick: bool) -> tuple[list[Figure], list[Timing]]:
    """The forehead figures (Figures 11, 12) into ``out``.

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
    from skinwrinkles.experiments.forehead import run_experiment
    from skinwrinkles.io.output import save_json
    t0 = time.perf_counter()
    res = run_experiment(quick=quick)
    secs = time.perf_counter() - t0
    out = Path(out)
    figs = write_figures(lambda name: out / name, res)
    save_json(out / "forehead.json", res.summary)
    d = res.summary["distances"]
    timings = [Timing("forehead experiment (filter, generate, compare, fit)", secs, "s"),
               Timing("forehead mean distance, hand-placed wrinkles",
                      d["hand"]["forehead"]["both"]["mean"], "mm", "0.5 mm (5 mm wrinkles)")]
    best = _best_fit(res.summary)
    if best:
        timings.append(Timing(f"forehead mean distance, {best[3:]} fitted wrinkles",
                              d[best]["forehead"]["both"]["mean"], "mm", "0.5 mm (5 mm wrinkles)"))
    timings.append(Timing("forehead ripple depth of the target (p95 - p5)",
                          res.summary["target"]["ripple_depth_mm"]["p95_p5"], "mm",
                          "about 5 mm wrinkles"))
    return figs, timings
