"""Time one batch (``skinwrinkles batch``) on a local Dask cluster of 1 and of 2 workers.

The batch: the bundled hand, its fine maps, a baked sequence and a render of
``--frames`` frames in chunks of ``--chunk``, and a glTF export (10 tasks with
the defaults). For each worker count a ``distributed.LocalCluster`` of that
many processes (one thread each) is started and warmed up by one run (imports,
numba's cache, the GL driver), then the batch is run ``--runs`` times into
fresh folders through ``--scheduler``, the workers' kept sessions dropped
before each run (so each prepares its sessions as a first run does); the
medians, the speedup of 2 workers over 1 and the efficiency (speedup / 2) are
printed. Also printed: the sum of the tasks' own times (from ``batch.json``)
and the share of the workers' time they fill (sum / (wall x workers)), which
says how much of the wall time the tasks are, whatever else runs on the
machine; and from the tasks' CPU times (``time.process_time`` of the worker,
less sensitive to other load than wall times) how much more work 2 workers do
(each prepares its own sessions) and the speedup the busiest worker's CPU
time allows; and once per count the whole command as a user runs it (``--workers
N``, the cluster's start included).

    .venv/bin/python benchmarks/bench_batch.py [--runs 3] [--frames 16] [--chunk 4]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

JOBS = """
[batch]
frames_per_task = {chunk}

[[job]]
name = "hand"
scene = "hand"
outputs = ["fine", "animate", "render", "export"]
frames = {frames}
size = {size}
render_size = {render_size}
"""


def run_batch(jobs: Path, out: Path, scheduler: str) -> tuple[float, float, float, float]:
    """Wall seconds of one batch on a running cluster, and of its tasks: the sum of their
    wall seconds, of their CPU seconds, and the largest sum of CPU seconds of one worker."""
    from skinwrinkles.cli import main
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(["batch", str(jobs), "--scheduler", scheduler, "--out", str(out), "--quiet"])
    wall = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"the batch failed (exit {code})")
    t = json.loads((out / "batch.json").read_text())["timings"]
    per: dict[str, float] = {}
    for w, c in zip(t["tasks[].worker"], t["tasks[].cpu_seconds"]):
        per[w] = per.get(w, 0.0) + c
    return (wall, float(sum(t["tasks[].seconds"])), float(sum(t["tasks[].cpu_seconds"])),
            max(per.values()))


def forget_sessions() -> None:
    """On a worker: drop the sessions it keeps for a job's next chunks."""
    from skinwrinkles.commands import batch_tasks
    batch_tasks.forget_sessions()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--chunk", type=int, default=4)
    ap.add_argument("--size", type=int, default=256, help="texture side of every output")
    ap.add_argument("--render-size", type=int, default=128)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    a = ap.parse_args()
    from distributed import Client, LocalCluster
    tmp = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    jobs = tmp / "jobs.toml"
    jobs.write_text(JOBS.format(chunk=a.chunk, frames=a.frames, size=a.size,
                                render_size=a.render_size))
    n_tasks = 2 + 2 * -(-a.frames // a.chunk)
    print(f"batch: hand, fine + animate + render + export, {a.frames} frames in chunks of "
          f"{a.chunk}, maps {a.size}, renders {a.render_size}: {n_tasks} tasks; "
          f"{a.runs} runs per worker count")
    med: dict[int, float] = {}
    cpu: dict[int, float] = {}
    cpu_busiest: dict[int, float] = {}
    for n in a.workers:
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            client.wait_for_workers(n)
            run_batch(jobs, tmp / f"warm-{n}", cluster.scheduler_address)
            walls, sums, cpus, busiest = [], [], [], []
            for r in range(a.runs):
                client.run(forget_sessions)       # each run prepares its sessions anew
                w, s, c, b = run_batch(jobs, tmp / f"w{n}-{r}", cluster.scheduler_address)
                walls.append(w)
                sums.append(s)
                cpus.append(c)
                busiest.append(b)
        med[n] = statistics.median(walls)
        cpu[n] = statistics.median(cpus)
        cpu_busiest[n] = statistics.median(busiest)
        ms = statistics.median(sums)
        runs = ", ".join(f"{w:.2f}" for w in walls)
        print(f"  {n} worker(s): median {med[n]:.2f} s (runs {runs}); "
              f"tasks' own time {ms:.2f} s, filling {ms / (med[n] * n):.0%} of the workers' time; "
              f"CPU time {cpu[n]:.2f} s, {cpu_busiest[n]:.2f} s on the busiest worker")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "skinwrinkles", "batch", str(jobs), "--workers",
                        str(n), "--out", str(tmp / f"cold-{n}"), "--quiet"], check=True,
                       stdout=subprocess.DEVNULL)
        print(f"    the whole command, --workers {n} (cluster start and imports included): "
              f"{time.perf_counter() - t0:.2f} s")
    if 1 in med and 2 in med:
        sp = med[1] / med[2]
        print(f"speedup of 2 workers over 1: {sp:.2f}x, efficiency {sp / 2:.0%}")
        est = cpu[1] / cpu_busiest[2]
        print(f"from CPU times (less sensitive to other load): 2 workers do "
              f"{cpu[2] / cpu[1]:.2f}x the work of 1; with a core each the batch would take the "
              f"busiest worker's {cpu_busiest[2]:.2f} s: speedup {est:.2f}x, "
              f"efficiency {est / 2:.0%}")
    print(f"(outputs in {tmp})")


if __name__ == "__main__":
    main()
