"""Draw the xatlas atlas of a closed bundled part: its charts on the body and in the unit square.

    python tools/atlas_picture.py [PART] [--size 512] [--padding 2] --out atlas.png

Left: the mesh seen from two sides, each triangle in its chart's colour; right:
the charts in texture space (v up, the unit square outlined, chart seams dark).
Prints the atlas report (:class:`skinwrinkles.texture.atlas.AtlasReport`).
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def main(argv: list[str] | None = None) -> int:
    """Draw the atlas of one bundled part to a PNG; print its report."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.texture.atlas import atlas_map

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", nargs="?", default="hand_arm")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--padding", type=int, default=2)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    p = load_part(args.part)
    V, F = np.asarray(p.V, float), np.asarray(p.F, np.int64)
    UV, FUV, rep = atlas_map(V, F, size=args.size, padding=args.padding)
    rng = np.random.default_rng(0)
    palette = rng.uniform(0.25, 0.95, size=(rep.charts, 3))
    colour = palette[rep.chart_of_face]
    fig = plt.figure(figsize=(15, 6), dpi=80)
    c = V.mean(0)
    r = np.ptp(V, 0).max() / 2
    for k, (elev, azim) in enumerate(((20, 60), (20, 240))):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        ax.add_collection3d(Poly3DCollection(V[F], facecolors=colour, edgecolors="none"))
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.view_init(elev=elev, azim=azim, vertical_axis="y")
        ax.set_axis_off()
        ax.set_title(f"{args.part}: {len(V)} vertices, {len(F)} triangles, closed"
                     if k == 0 else f"{rep.charts} charts (xatlas)")
    ax = fig.add_subplot(1, 3, 3)
    ax.add_collection(PolyCollection(UV[FUV], facecolors=colour, edgecolors=colour * 0.6,
                                     linewidths=0.2))
    ax.plot([0, 1, 1, 0, 0], [0, 0, 1, 1, 0], "k-", lw=0.8)
    ax.set_xlim(-0.01, 1.01)
    ax.set_ylim(-0.01, 1.01)
    ax.set_aspect("equal")
    ax.set_xlabel("u")
    ax.set_ylabel("v")
    ax.set_title(f"atlas {args.size} x {args.size}, padding {args.padding} texels: "
                 f"{100 * rep.utilization:.0f} % used, {rep.flipped} flipped,\n"
                 f"{rep.texel_mm:.2f} mm per texel, scale spread (p90/p10) "
                 f"{rep.scale_spread:.2f}", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out)
    print(json.dumps(rep.summary(), default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
