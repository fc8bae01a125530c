"""Scaling with the map size (issue 17, part 4): ``fine hand --size S``, time and peak memory.

For each size S (default 512 1024 2048 4096 8192) and each way of carving the two
fields concurrently (``threads``: one process, the compiled kernel releases the GIL;
``processes``: a worker process per field, its images sent back), the command runs
as its own child process under ``/usr/bin/time -v`` --repeat times; the medians of
the wall time, the carving time (``fine.json``) and the peak RSS are printed, with
the peak less the smallest size's as bytes a texel. ``--baseline SRC`` also runs
another source tree (say the main checkout's ``src`` before this change) with
threads, for a ratio measured in the same run (the machine may be loaded: the ratio
is the figure that does not depend on it). The figure (time and peak memory against
S, log-log) goes to ``docs/images/scaling_size.png``; ``--json`` writes the numbers.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_carve_scaling.py --repeat 3
    PYTHONPATH=src .venv/bin/python benchmarks/bench_carve_scaling.py --baseline ../main/src \
        --sizes 1024 4096 8192 --repeat 1
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import functools, sys
import skinwrinkles.session.carving as carving
from skinwrinkles.cli import main
size, pool, out = sys.argv[1], sys.argv[2], sys.argv[3]
if pool != "default":
    carving.carve_all = functools.partial(carving.carve_all, pool=pool)
sys.exit(main(["fine", "hand", "--size", size, "--out", out, "--quiet"]))
"""


def run_once(src: Path, size: int, pool: str) -> dict:
    """One ``fine hand --size size`` in a child process: wall s, carve s, peak bytes."""
    env = dict(os.environ, PYTHONPATH=str(src))
    with tempfile.TemporaryDirectory() as d:
        p = subprocess.run(["/usr/bin/time", "-v", sys.executable, "-c", CHILD, str(size), pool, d],
                           capture_output=True, text=True, env=env)
        if p.returncode != 0:
            raise SystemExit(f"fine --size {size} ({pool}, {src}) failed:\n{p.stderr[-2000:]}")
        rec = json.loads((Path(d) / "fine.json").read_text())
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1)) * 1024
    wall = 0.0
    for part in re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)",
                          p.stderr).group(1).split(":"):
        wall = wall * 60 + float(part)
    cpu = sum(float(re.search(rf"{k} time \(seconds\): ([\d.]+)", p.stderr).group(1))
              for k in ("User", "System"))
    t = rec.get("timings", rec).get("timings_s", {})
    return {"wall_s": wall, "cpu_s": cpu, "carve_s": t.get("carve_s", float("nan")),
            "write_s": t.get("write_s", float("nan")), "peak_bytes": rss}


def median_of(runs: list[dict]) -> dict:
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}


def plot(results: dict, sizes: list[int], path: Path, repeat: int = 1, note: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.4))
    style = {"threads": ("C0", "o", "-"), "processes": ("C1", "s", "--"),
             "baseline": ("C3", "^", ":")}
    for name, rows in results.items():
        xs = [s for s in sizes if str(s) in rows]
        c, m, ls = style.get(name, ("C2", "x", "-"))
        label = {"baseline": "before (threads, float64 images)"}.get(name, name)
        a.plot(xs, [rows[str(s)]["wall_s"] for s in xs], color=c, marker=m, ls=ls,
               label=f"{label}: wall")
        a.plot(xs, [rows[str(s)]["cpu_s"] for s in xs], color=c, marker=m, ls=ls, lw=0.8,
               alpha=0.5, mfc="none", label=f"{label}: CPU (user + system)")
        b.plot(xs, [rows[str(s)]["peak_bytes"] / 2**30 for s in xs], color=c, marker=m, ls=ls,
               label=label)
    ref = [s * s for s in sizes]
    for ax, ylabel, title in ((a, "wall time, s", "fine hand --size S: time"),
                              (b, "peak RSS, GiB", "fine hand --size S: peak memory")):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xticks(sizes, [str(s) for s in sizes])
        ax.set_xlabel("map size S (S x S texels, both fields)")
        ax.set_ylabel(ylabel)
        ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    # slope guide: cost proportional to the texel count
    first = results.get("threads") or next(iter(results.values()))
    if str(sizes[-1]) in first:
        top = first[str(sizes[-1])]["peak_bytes"] / 2**30
        b.plot(sizes, [top * r / ref[-1] for r in ref], color="grey", lw=0.8, ls="-.",
               label="proportional to S^2")
    a.legend(fontsize=8)
    b.legend(fontsize=8)
    runs = "1 run" if repeat == 1 else f"median of {repeat} runs"
    fig.suptitle(f"skinwrinkles fine hand: cost against map size ({runs} each){'; ' + note if note else ''}",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[512, 1024, 2048, 4096, 8192])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pools", nargs="+", default=["threads", "processes"])
    ap.add_argument("--baseline", type=Path, default=None,
                    help="another source tree to run with threads, for a ratio")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs/images/scaling_size.png")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--replot", type=Path, default=None,
                    help="only draw the figure again from a --json file")
    ap.add_argument("--note", default="", help="added to the figure's title")
    a = ap.parse_args()
    if a.replot is not None:
        d = json.loads(a.replot.read_text())
        plot(d["results"], d["sizes"], a.figure, d["repeat"], a.note)
        print(f"wrote {a.figure}")
        return
    src = ROOT / "src"
    variants = [(pool, src, pool) for pool in a.pools]
    if a.baseline is not None:
        variants.append(("baseline", a.baseline.resolve(), "default"))
    for _, s, pool in variants:           # compile (or load numba's cache) before timing
        run_once(s, 64, pool)
    results: dict = {name: {} for name, _, _ in variants}
    print(f"{'variant':<10} {'size':>6} {'wall s':>8} {'cpu s':>8} {'carve s':>8} "
          f"{'write s':>8} {'peak MiB':>9} {'B/texel':>8}", flush=True)
    base_peak = {}
    for size in a.sizes:
        for name, s, pool in variants:
            m = median_of([run_once(s, size, pool) for _ in range(a.repeat)])
            results[name][str(size)] = m
            base_peak.setdefault(name, (size, m["peak_bytes"]))
            s0, p0 = base_peak[name]
            per = (m["peak_bytes"] - p0) / (size * size - s0 * s0) if size > s0 else float("nan")
            print(f"{name:<10} {size:>6} {m['wall_s']:8.2f} {m['cpu_s']:8.2f} "
                  f"{m['carve_s']:8.2f} {m['write_s']:8.2f} {m['peak_bytes'] / 2**20:9.0f} "
                  f"{per:8.1f}", flush=True)
    if "baseline" in results and "threads" in results:
        for size in a.sizes:
            n, o = results["threads"][str(size)], results["baseline"][str(size)]
            print(f"size {size}: time {n['wall_s'] / o['wall_s']:.2f} x, cpu "
                  f"{n['cpu_s'] / o['cpu_s']:.2f} x, peak {n['peak_bytes'] / o['peak_bytes']:.2f} x "
                  "the baseline's (same run)")
    if a.json is not None:
        a.json.write_text(json.dumps({"sizes": a.sizes, "repeat": a.repeat, "results": results},
                                     indent=1))
    plot(results, a.sizes, a.figure, a.repeat, a.note)
    print(f"wrote {a.figure}")


if __name__ == "__main__":
    main()
