"""Scaling with the triangle count (issue 17, part 4): a face from 4,000 to 1M triangles.

The bundled MakeHuman face is subdivided (``igl.upsample``: 4x the triangles per level,
4,020 -> 16,080 -> 64,320 -> 257,280 -> 1,029,120) and written as a mesh file; a scene maps it
(the face scene's planar harmonic map), places Waters' muscles by its landmarks
(``animation.landmarks``) and animates a brow raise. Each level runs in its own child
process (peak RSS from ``/usr/bin/time -v``), which times, medians of ``--repeat`` runs:

- ``map``: the texture-space map (projection and harmonic solve);
- ``update``: the per-frame update (Equation 4 for both fields, modulation, normals),
  given the deformed positions;
- ``deform``: the muscles moving the mesh.

The figure (time per stage and peak memory against triangles, log-log) goes to
``docs/images/scaling_triangles.png``; ``--json`` writes the numbers.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_triangles.py --levels 0 1 2 3 4 --repeat 3
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, statistics, sys, time
from pathlib import Path
import numpy as np, igl
from skinwrinkles.io.meshes import write_obj
from skinwrinkles.mesh.parts import load_part
from skinwrinkles.motion.muscles import face_landmark_points
from skinwrinkles.scene import load_scene
from skinwrinkles.session import Session
level, repeat, out = int(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
face = load_part("face")
V, F = face.V, face.F
for _ in range(level):
    V, F = igl.upsample(V, F)
write_obj(out / "m.obj", V, F)
pts = face_landmark_points(face.V, face.groups, face.meta)
lm = ", ".join(f"{k} = [{', '.join(repr(float(c)) for c in v)}]" for k, v in pts.items())
(out / "s.toml").write_text(
    '[scene]\nname = "face"\n[part]\nmesh = "m.obj"\n[mapping]\nmethod = "planar"\n'
    'axis = [0.0, 0.0, 1.0]\nup = [0.0, 1.0, 0.0]\nminimize = "harmonic"\n'
    'weights = "mean_value"\nconvexify = 1.0\n'
    '[[field]]\nname = "a"\nkind = "vector"\n[[field.vectors]]\nnear_uv = [0.5, 0.5]\n'
    'angle = 0.0\nmagnitude = 0.5\n[[field]]\nname = "b"\nkind = "vector"\n'
    '[[field.vectors]]\nnear_uv = [0.5, 0.5]\nangle = 90.0\nmagnitude = 0.5\n[fine]\nsize = 64\n'
    f'[animation]\nkind = "muscles"\npreset = "brow_raise"\nlandmarks = {{ {lm} }}\n')
scene = load_scene(out / "s.toml")
t_map, t_upd, t_def = [], [], []
for r in range(repeat):
    s = Session(scene, size=64)
    t0 = time.perf_counter(); _ = s.texture_space; t_map.append(time.perf_counter() - t0)
    _ = s.mesh_fields, s.updater
    t = s.duration / 2
    for k in range(3):
        t0 = time.perf_counter(); P = s.deformed(t); t_def.append(time.perf_counter() - t0)
        t0 = time.perf_counter(); s.updater.update(P); t_upd.append(time.perf_counter() - t0)
print(json.dumps({"triangles": int(len(F)), "vertices": int(len(V)),
                  "map_s": statistics.median(t_map), "update_s": statistics.median(t_upd),
                  "deform_s": statistics.median(t_def)}))
"""


def run_level(level: int, repeat: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["/usr/bin/time", "-v", sys.executable, "-c", CHILD, str(level), str(repeat), tmp]
        res = subprocess.run(cmd, capture_output=True, text=True,
                             env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"})
        if res.returncode != 0:
            raise SystemExit(res.stderr[-3000:])
        rec = json.loads([ln for ln in res.stdout.splitlines() if ln.startswith("{")][-1])
        kb = re.search(r"Maximum resident set size \(kbytes\): (\d+)", res.stderr)
        rec["peak_mib"] = int(kb.group(1)) / 1024 if kb else float("nan")
        return rec


def plot(rows: list[dict], path: Path, note: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tri = [r["triangles"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for key, label in (("map_s", "map (projection + harmonic solve)"),
                       ("deform_s", "deform (Waters muscles)"),
                       ("update_s", "per-frame update (Eq. 4, 5, normals)")):
        a.loglog(tri, [r[key] for r in rows], "o-", label=label)
    a.loglog(tri, [rows[0]["update_s"] * t / tri[0] for t in tri], "k:", lw=1,
             label="linear in triangles")
    a.set_xlabel("triangles")
    a.set_ylabel("seconds (median)")
    a.legend(fontsize=8)
    a.grid(True, which="both", alpha=0.3)
    b.loglog(tri, [r["peak_mib"] for r in rows], "o-", color="C3")
    b.set_xlabel("triangles")
    b.set_ylabel("peak RSS, MiB")
    b.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"Cost against triangle count (face, subdivided) {note}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--levels", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--json", default=str(ROOT / "docs" / "images" / "scaling_triangles.json"))
    p.add_argument("--figure", default=str(ROOT / "docs" / "images" / "scaling_triangles.png"))
    a = p.parse_args()
    rows = []
    print(f"{'triangles':>10} {'map s':>8} {'deform s':>9} {'update s':>9} {'peak MiB':>9}")
    for lv in a.levels:
        r = run_level(lv, a.repeat)
        rows.append(r)
        print(f"{r['triangles']:>10,} {r['map_s']:8.3f} {r['deform_s']:9.4f} "
              f"{r['update_s']:9.4f} {r['peak_mib']:9.0f}", flush=True)
    Path(a.json).write_text(json.dumps(rows, indent=1))
    plot(rows, Path(a.figure), f"(medians of {a.repeat})")


if __name__ == "__main__":
    main()
