"""Plot M(s), the reconstructed Equation 5, for several s_full (docs/images/modulation_s_full.png).

    .venv/bin/python tools/plot_modulation.py [OUT.png]

Two panels, r = 0 (the face's expression wrinkles) and r = 0.5 (the paper's fine
wrinkles), each with s_full = 1 (the paper's reading), 0.5, 0.25 and 0.1; the
shaded band is the 0.1 to 0.3 shrinkage real skin reaches across an expression line.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def main(out: str | None = None) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from skinwrinkles.dynamics.modulation import modulation
    from skinwrinkles.io.output import atomic_path

    path = Path(out or Path(__file__).resolve().parents[1] / "docs" / "images" /
                "modulation_s_full.png")
    s = np.linspace(-0.4, 1.0, 701)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for ax, r in zip(axes, (0.0, 0.5)):
        ax.axvspan(0.1, 0.3, color="0.9", label="skin at an expression peak")
        for sf in (1.0, 0.5, 0.25, 0.1):
            ax.plot(s, modulation(s, r, sf), lw=1.8,
                    label=f"s_full = {sf:g}" + (" (paper)" if sf == 1.0 else ""))
        ax.axhline(0.8, color="0.5", lw=0.8, ls=":")
        ax.set_title(f"r = {r:g}")
        ax.set_xlabel("shrinkage s (Equation 4)")
        ax.set_xlim(s[0], s[-1])
        ax.set_ylim(-0.02, 1.05)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("M(s): height relative to full")
    axes[1].legend(loc="lower right", fontsize=8)
    fig.suptitle("Equation 5 (reconstructed) of s / s_full: C1 at 0, full height from s = s_full")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


if __name__ == "__main__":
    print(main(sys.argv[1] if len(sys.argv) > 1 else None))
