"""Benchmark: the whole per-frame update of an animated, wrinkled hand.

Skinning (linear blend, sparse weights, the rig's Skinner), shrinkage for both
fine fields and every large wrinkle (Equation 4), modulation (Equation 5),
large-wrinkle displacement, normals of the deformed displaced mesh (where the large
wrinkles touch it, from the folds' own slopes; a second line gives the frame with
facet normals everywhere, as the paper's and the frozen copy's). The paper's whole frame,
rendering included, took 156 ms (6.4 fps) on the 34,000-triangle hand.

Uses the bundled hand refined around its scene's large wrinkles when the
pipeline can build it; otherwise (or with --synthetic) a refined grid of the
same size with a synthetic rig. Prints medians of several runs.

    .venv/bin/python benchmarks/bench_frame.py [--synthetic] [--repeats 200] [--no-before] [--face]

The first line is the whole frame, median first: the CPU path, every normal computed
(what exports write). The next line is the viewer's GL path (``update(...,
folds_per_pixel=True)``): the fold normals left to the fragment shader, which tilts
the undisplaced normals by the fold map. On two threads (``--threads 2``, or auto's
pick) the update runs as two tasks side by side (core.concurrency.run_pair) and the
skinning as two halves; the serial path's whole frame and per-stage breakdown follow
(the same bits, checked). With the previous implementation
(benchmarks/frame_before.py, a frozen copy of commit 246eb60) each stage is timed
before and after in the same run, with the ratio, and the two paths' numbers are
compared (max relative difference; the check fails above 1e-9); the fold normals are
checked against their kernel at commit 0403375 (benchmarks/before_0403375.py) the same
way. With --face, the bundled ICT face (split at its UV seams) is timed too: its
update with the seam weld inside, against the wrapper that welded it before (its bits
must be the same).
"""

from __future__ import annotations

import argparse
import time
from types import SimpleNamespace

import numpy as np
import scipy.sparse as sp


def synthetic(nx: int = 131, n_bones: int = 20, n_wrinkles: int = 12, seed: int = 0):
    """A (nx x nx) grid (2 (nx-1)^2 triangles) bent by a chain of bones."""
    from skinwrinkles.motion.skeleton import Skeleton
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, nx))
    uv = np.c_[xs.ravel(), ys.ravel()]
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(nx - 1))
    a = (j * nx + i).ravel()
    F = np.r_[np.c_[a, a + 1, a + nx + 1], np.c_[a, a + nx + 1, a + nx]].astype(np.int64)
    V = np.c_[uv * 100.0, np.zeros(len(uv))]
    heads = np.c_[np.full(n_bones, 50.0), np.linspace(0, 100, n_bones + 1)[:-1], np.zeros(n_bones)]
    tails = heads + [0, 100.0 / n_bones, 0]
    sk = Skeleton([f"b{k}" for k in range(n_bones)], np.arange(n_bones) - 1, heads, tails)
    # each vertex: its bone and its neighbours, 4 nonzeros
    b = np.minimum((V[:, 1] / (100.0 / n_bones)).astype(int), n_bones - 1)
    cols = np.clip(b[:, None] + np.array([-1, 0, 1, 2]), 0, n_bones - 1)
    w = rng.random(cols.shape) + np.array([0.1, 1, 0.3, 0.05])
    W = sp.csr_matrix((w.ravel(), (np.repeat(np.arange(len(V)), 4), cols.ravel())),
                      shape=(len(V), n_bones))
    W = sp.diags(1.0 / np.asarray(W.sum(axis=1)).ravel()) @ W
    fields = [np.tile([1.0, 0.0], (len(V), 1)) + 0.1 * rng.normal(size=(len(V), 2)),
              np.tile([0.0, 1.0], (len(V), 1)) + 0.1 * rng.normal(size=(len(V), 2))]
    ids, prof, tang, wr = [], [], [], []
    for k in range(n_wrinkles):
        y0 = (k + 0.5) / n_wrinkles
        sel = np.flatnonzero(np.abs(uv[:, 1] - y0) < 0.02)
        ids.append(sel)
        l = np.abs(uv[sel, 1] - y0) * 100.0
        prof.append(0.8 * (l / 0.8 - 1) * np.exp(-l / 0.8))
        tang.append(np.tile([1.0, 0.0], (len(sel), 1)))
        wr.append(SimpleNamespace(r=1.0))
    ws = SimpleNamespace(ids=ids, profile=prof, tangent=tang, wrinkles=wr)
    rot = {f"b{k}": [6.0, 0.0, 0.0] for k in range(n_bones)}
    return SimpleNamespace(V=V, F=F, UV=uv, wrap_u=False, W=W, skeleton=sk, fields=fields,
                           wrinkles=ws, rotations=rot, source="synthetic refined grid")


#: the largest relative difference allowed between the new path and the frozen one
#: (both compute in float64; only the order of a few operations differs)
TOLERANCE = 1e-9

#: the clock of median_ms: wall time, or with --clock cpu this thread's CPU time (time
#: spent waiting for a core on a busy machine is not counted; one thread only)
CLOCK = time.perf_counter


def median_ms(fn, repeats: int) -> tuple[float, float]:
    """Median and best of ``repeats`` runs, ms (the best shows the cost on an idle core)."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = CLOCK()
        fn()
        ts.append(CLOCK() - t0)
    return 1000.0 * float(np.median(ts)), 1000.0 * float(np.min(ts))


#: runs of one path in a row before the other's (median_ms_interleaved)
BLOCK = 10


def median_ms_interleaved(fns, repeats: int) -> list[tuple[float, float]]:
    """:func:`median_ms` of several functions, in blocks of BLOCK runs taken in turn.

    On a busy machine the load changes within seconds: timing one path after
    the other compares different loads; blocks in turn give both the same.
    """
    for fn in fns:
        fn()
    ts = [[] for _ in fns]
    for _ in range(max(1, repeats // BLOCK)):
        for i, fn in enumerate(fns):
            for _ in range(BLOCK):
                t0 = CLOCK()
                fn()
                ts[i].append(CLOCK() - t0)
    return [(1000.0 * float(np.median(t)), 1000.0 * float(np.min(t))) for t in ts]


def _rel(a, b) -> float:
    """max |a - b| / max |b| (0 for two empty arrays)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)) if b.size else 0.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--synthetic", action="store_true", help="use the synthetic grid")
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--threads", default="auto",
                    help="threads of the update: a number, or auto (default): whichever of 1 "
                         "(serial loops) and 2 (two tasks side by side, core.concurrency."
                         "run_pair: best on an idle machine) gives the faster update here and "
                         "now")
    ap.add_argument("--no-before", action="store_true",
                    help="skip the previous implementation (benchmarks/frame_before.py)")
    ap.add_argument("--face", action="store_true",
                    help="also time the bundled ICT face (split at its UV seams: the update "
                         "with its seam welding, against the wrapper that welded it before)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="wall time (default), or this thread's CPU time: on a busy machine "
                         "it leaves out the time spent waiting for a core (implies 1 thread)")
    args = ap.parse_args()
    import os
    global CLOCK
    if args.clock == "cpu":
        CLOCK = time.thread_time
        args.threads = "1"
    from skinwrinkles.dynamics.frame import FrameUpdater
    from skinwrinkles.motion.skeleton import Skinner, skin
    data = None
    if not args.synthetic:
        try:
            from skinwrinkles.session import build_animation
            data = build_animation("hand", preset="fist", for_bench=True)
        except Exception as e:  # the bundled data may not be there yet
            print(f"(bundled hand not usable: {e}; using the synthetic grid)")
    if data is None:
        data = synthetic()
    auto = args.threads == "auto"
    if auto:
        import numba
        Vt = data.skeleton.skinning_matrices(data.rotations)
        Vt = skin(data.V, data.W, Vt)
        trial = {}
        for th in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            u = FrameUpdater(data.V, data.F, data.UV, data.wrap_u, data.fields, 0.5,
                             data.wrinkles, threads=th)
            trial[th] = median_ms(lambda: u.update(Vt), max(20, args.repeats // 4))[0]
        args.threads = min(trial, key=trial.get)
        print("threads: auto, update median " +
              ", ".join(f"{k} thread(s) {v:.3f} ms" for k, v in trial.items()) +
              f": using {args.threads}")
    args.threads = int(args.threads)
    up = FrameUpdater(data.V, data.F, data.UV, data.wrap_u, data.fields, 0.5, data.wrinkles,
                      threads=args.threads)
    W, sk, rot, R = data.W, data.skeleton, data.rotations, args.repeats
    n_large = sum(len(i) for i in data.wrinkles.ids) if data.wrinkles is not None else 0
    print(f"mesh: {data.source}: {len(data.V):,} vertices, {len(data.F):,} triangles, "
          f"{len(sk)} bones, "
          f"{0 if data.wrinkles is None else len(data.wrinkles.ids)} large wrinkles "
          f"({n_large:,} touched vertex entries)")

    def measure(paths):
        """Time each path's stages, blocks of BLOCK runs of one path after the other's
        (both see the same load; within a block the caches are warm, as in a player)."""
        prep = []
        for fk_fn, skin_fn, upd in paths:
            M = fk_fn(sk, rot)
            Vd = skin_fn(data.V, W, M, args.threads)
            prep.append(SimpleNamespace(M=M, Vd=Vd, buf=np.empty_like(Vd), st=upd.update(Vd)))

        def jobs(i):
            (fk_fn, skin_fn, upd), p = paths[i], prep[i]
            return {
                "forward kinematics": lambda: fk_fn(sk, rot),
                "skinning (LBS)": lambda: skin_fn(data.V, W, p.M, args.threads),
                "update (3 stages)": lambda: upd.update(p.Vd),
                "stages": lambda: p.stages.append(upd.update(p.Vd).timings),
                "whole frame, new arrays":
                    lambda: upd.update(skin_fn(data.V, W, fk_fn(sk, rot), args.threads)),
                # what a player that draws each frame at once does: one set of output arrays
                "whole frame": lambda: upd.update(
                    skin_fn(data.V, W, fk_fn(sk, rot), args.threads, out=p.buf), out=p.st)}

        res = [{} for _ in paths]
        for p in prep:
            p.stages = []
        for name in jobs(0):
            fns = [jobs(i)[name] for i in range(len(paths))]
            for i, v in enumerate(median_ms_interleaved(fns, R)):
                res[i][name] = v
        for i, p in enumerate(prep):
            st = p.stages
            res[i]["stages"] = {k: (1000 * float(np.median([t[k] for t in st])),
                                    1000 * float(np.min([t[k] for t in st]))) for k in st[0]}
        return [(r, paths[i][2].update(prep[i].Vd), prep[i].M, prep[i].Vd)
                for i, r in enumerate(res)]

    # the new path skins as the session's rig does: a Skinner laid out once
    skinner = Skinner(data.V, W, threads=args.threads)
    paths = [(lambda s, r: s.skinning_matrices(r),
              lambda V, W, M, th, out=None: skinner(M, out=out), up)]
    old = None
    if not args.no_before:
        import sys
        from pathlib import Path
        sys.path.insert(0, str(Path(__file__).parent))
        import frame_before as fb
        # serial: its parallel loops are OpenMP's, whose threads spin after each region
        # and would take the core the new path's helper thread runs on
        up0 = fb.FrameUpdaterBefore(data.V, data.F, data.UV, data.wrap_u, data.fields, 0.5,
                                    data.wrinkles, threads=1)
        paths.append((fb.skinning_matrices_before,
                      lambda V, W, M, th, out=None: fb.skin_before(V, W, M, 1, out=out), up0))
    # the paper's normals (facets everywhere), to set beside the fold normals' cost
    up_f = FrameUpdater(data.V, data.F, data.UV, data.wrap_u, data.fields, 0.5, data.wrinkles,
                        threads=args.threads, fold_normals=False)
    folds = up_f._fold is None and up._fold is not None
    if folds:
        paths.insert(1, (paths[0][0], paths[0][1], up_f))
    # on two threads the stages run side by side: the serial path's breakdown beside it
    serial = None
    if args.threads > 1:
        sk1 = Skinner(data.V, W, threads=1)
        up_1 = FrameUpdater(data.V, data.F, data.UV, data.wrap_u, data.fields, 0.5,
                            data.wrinkles, threads=1)
        paths.insert(1, (paths[0][0], lambda V, W, M, th, out=None: sk1(M, out=out), up_1))
    # the viewer's GL path: the folds shaded per fragment, no fold normals on the CPU
    pixel = None
    if up._fold is not None:
        paths.insert(1, (paths[0][0], paths[0][1], SimpleNamespace(
            update=lambda V, out=None: up.update(V, out=out, folds_per_pixel=True))))
    measured = measure(paths)
    if up._fold is not None:
        pixel = measured[1][0]
        measured = measured[:1] + measured[2:]
    if args.threads > 1:
        serial, st_1 = measured[1][0], measured[1][1]
        measured = measured[:1] + measured[2:]
        for k in ("V", "N", "s_fine"):
            if not np.array_equal(getattr(measured[0][1], k), getattr(st_1, k)):
                raise SystemExit(f"{k} on {args.threads} threads differs from the serial bits")
    if folds:
        facets, st_f = measured[1][0], measured[1][1]
        measured = measured[:1] + measured[2:]
    new, st, M, Vd = measured[0]
    if not args.no_before:
        old, st0, M0, Vd0 = measured[1]
        # the numbers the two paths give (relative to the largest value of each)
        dev = {"skinning matrices": _rel(M, M0), "skinned V": _rel(Vd, Vd0),
               "s_fine": _rel(st.s_fine, st0.s_fine), "m_fine": _rel(st.m_fine, st0.m_fine),
               "s_large": _rel(np.concatenate(st.s_large or [np.zeros(0)]),
                               np.concatenate(st0.s_large or [np.zeros(0)])),
               "M large": _rel(np.concatenate(st.large_amplitude or [np.zeros(0)]),
                               np.concatenate(st0.large_amplitude or [np.zeros(0)])),
               "displaced V": _rel(st.V, st0.V)}
        if folds:
            # before had facet normals: the same path with them, and the fold path's
            # rows that no fold writes
            free = np.ones(len(st.N), dtype=bool)
            free[up._fold.touched] = False
            dev["N (facets)"] = _rel(st_f.N, st0.N)
            dev["N (no fold)"] = _rel(st.N[free], st0.N[free])
        else:
            dev["N"] = _rel(st.N, st0.N)
    if folds:
        # the fold normals against their kernel at commit 0403375 (before_0403375.py)
        import sys
        from pathlib import Path
        sys.path.insert(0, str(Path(__file__).parent))
        import before_0403375 as b3
        tch = up._fold.touched
        N3, base3, amp3 = np.zeros_like(st.N), np.zeros_like(st.N), np.zeros(len(st.N))
        b3.apply_before(up._fold, Vd, N3, np.concatenate(st.large_amplitude), base3, amp3)
        dev = dev if old else {}
        dev["N (folds) vs 0403375"] = _rel(st.N[tch], N3[tch])
        dev["fold base, amplitude"] = max(_rel(st.fold[0][tch], base3[tch]),
                                          _rel(st.fold[1], amp3))
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, "
          f"{up.threads} thread(s), {args.clock} clock; median / best of {R} runs, ms")

    def row(name, v, v0, indent=""):
        line = f"{indent}{name:{21 - len(indent)}s}{v[0]:8.3f} / {v[1]:7.3f}"
        if v0 is not None:
            line += f"    before {v0[0]:8.3f} / {v0[1]:7.3f}   x{v0[0] / v[0]:5.1f} / x{v0[1] / v[1]:5.1f}"
        return line

    print(row("whole frame", new["whole frame"], old["whole frame"] if old else None)
          + "   (target < 1 ms; paper 156 ms incl. rendering)")
    if pixel is not None:
        print(row("whole, folds per pixel", pixel["whole frame"], None)
              + "   (the viewer's GL path: the fragment shader tilts the normals)")
    for k in ("forward kinematics", "skinning (LBS)"):
        print(row(k, new[k], old[k] if old else None))
    for k, v in new["stages"].items():
        print(row(k, v, old["stages"].get(k) if old else None, "  "))
    print(row("update (3 stages)", new["update (3 stages)"],
              old["update (3 stages)"] if old else None))
    print(row("whole, new arrays", new["whole frame, new arrays"],
              old["whole frame, new arrays"] if old else None))
    if folds:
        print(row("whole, facet normals", facets["whole frame"],
                  old["whole frame"] if old else None)
              + f"   (the paper's normals; folds touch {len(up._fold.touched):,} vertices)")
        if "normals" in facets["stages"]:
            print(row("normals, facets", facets["stages"]["normals"],
                      old["stages"]["normals"] if old else None, "  "))
    if serial is not None:
        print(row("whole, 1 thread", serial["whole frame"], None)
              + "   (the same bits; its stages, one after the other:)")
        for k in ("forward kinematics", "skinning (LBS)"):
            print(row(k, serial[k], None, "  "))
        for k, v in serial["stages"].items():
            print(row(k, v, None, "  "))
    if old or folds:
        print("new vs before, max relative difference: " +
              ", ".join(f"{k} {v:.1e}" for k, v in dev.items()))
        bad = {k: v for k, v in dev.items() if not v <= TOLERANCE}
        if bad:
            raise SystemExit(f"new and before differ by more than {TOLERANCE:g}: {bad}")
    if args.face:
        face(args, row)


def face(args, row) -> None:
    """The update of the bundled ICT face, a mesh split at its UV seams and welded each
    frame: inside the FrameUpdater now, a wrapper around it before (before_0403375.py)."""
    import copy
    import sys
    from pathlib import Path
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session.runtime import Session
    sys.path.insert(0, str(Path(__file__).parent))
    import before_0403375 as b3
    s = Session(load_scene("face"), carve=False).prepare()
    up = s.make_updater(threads=args.threads)
    inner = copy.copy(up)
    inner._weld = None                     # the same updater, unwelded
    wrapped = b3.SeamWeldedBefore(inner, s.V)
    Vd = s.deformed(0.5 * s.duration)
    a, b = up.update(Vd), wrapped.update(Vd)
    same = np.array_equal(a.V, b.V) and np.array_equal(a.N, b.N)
    c = inner.update(Vd)
    stages = []
    (new, old, bare) = median_ms_interleaved(
        [lambda: stages.append(up.update(Vd, out=a).timings),
         lambda: wrapped.update(Vd, out=b), lambda: inner.update(Vd, out=c)], args.repeats)
    w = 1000 * float(np.median([t.get("seam weld", np.nan) for t in stages]))
    wb = 1000 * float(np.min([t.get("seam weld", np.nan) for t in stages]))
    print(f"face: {s.scene.name!r}, {len(s.V):,} vertices, {len(s.F):,} triangles, "
          f"{len(up._weld[1]) if up._weld else 0:,} seam copies, {s.rig.kind} rig; "
          f"welded bits {'the same as' if same else 'DIFFERENT from'} the wrapper's")
    print(row("face update", new, old))
    print(row("seam weld", (w, wb), (old[0] - bare[0], old[1] - bare[1]), "  ")
          + "   (before: the wrapper's share)")
    if not same:
        raise SystemExit("the welded face differs from the wrapper's")


if __name__ == "__main__":
    main()
