"""Time ``infer`` (issue 15): compression, fields, tracing and fitting, on the face and the hand.

The face is the ICT-FaceKit forehead (1,391 vertices) with its brow raise
low-passed at 30 mm (one pose); the hand is the bundled hand scene's fist and
spread (``--frames`` poses) in its own two charts, and the closed hand_arm's fist in
an xatlas atlas (``mapping.method = "atlas"``, as ``skinwrinkles infer hand_arm``
maps it; ``--no-atlas`` leaves it out). Prints the median of ``--runs`` runs of the whole
:func:`skinwrinkles.inference.infer.infer` call and of each step.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_infer.py [--runs 5] [--frames 12]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

from skinwrinkles.experiments.forehead import load_forehead
from skinwrinkles.inference.infer import InferOptions, infer
from skinwrinkles.scene import load_scene
from skinwrinkles.session import Session


def cases(frames: int, atlas: bool = True):
    fh = load_forehead()
    yield "face (ICT forehead, brow raise)", fh.V, fh.F, fh.UV, fh.smooth[None], InferOptions(), None
    hand = load_scene("hand")
    s = Session(dataclasses.replace(hand, large=dataclasses.replace(hand.large, wrinkles=[])),
                carve=False)
    P = np.stack([s.deformed(float(t)) for t in s.times(frames)])
    yield (f"hand (fist and spread, {frames} frames)", s.V, s.F, s.UV, P,
           InferOptions(wavelength=3.0, min_length=2.0), 0)
    if atlas:   # the closed hand_arm, as `skinwrinkles infer hand_arm` maps it (xatlas)
        arm = load_scene("hand_arm")
        arm = dataclasses.replace(arm, mapping=dataclasses.replace(arm.mapping, method="atlas"))
        s = Session(arm, carve=False)
        P = np.stack([s.deformed(float(t)) for t in s.times(frames)])
        yield (f"hand_arm (closed, xatlas atlas, fist, {frames} frames)", s.V, s.F, s.UV, P,
               InferOptions(wavelength=3.0, min_length=2.0), 0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--no-atlas", action="store_true", help="leave out the hand_arm case "
                    "(a build whose bundled parts take no atlas)")
    ap.add_argument("--follow-field", action="store_true", help="infer with follow_field = "
                    "true (curves keep to the field where no ridge is within reach)")
    a = ap.parse_args(argv)
    for name, V, F, UV, P, o, rest in cases(a.frames, not a.no_atlas):
        o = dataclasses.replace(o, follow_field=a.follow_field)
        infer(V, F, UV, P, o, rest_pose=rest)            # warm-up (numba, caches)
        total, steps = [], {}
        for _ in range(a.runs):
            t0 = time.perf_counter()
            res = infer(V, F, UV, P, o, rest_pose=rest)
            total.append(time.perf_counter() - t0)
            for k, v in res.seconds.items():
                steps.setdefault(k, []).append(v)
        per = ", ".join(f"{k} {statistics.median(v) * 1e3:.0f} ms" for k, v in steps.items()
                        if k != "total")
        print(f"{name}: infer median {statistics.median(total):.3f} s over {a.runs} runs "
              f"({len(V)} vertices, {len(P)} poses, {len(res.wrinkles)} wrinkles); {per}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
