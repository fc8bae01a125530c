"""Benchmark: the per-frame cost of each motion source, on the refined hand and the ICT face.

For each source the scene's Session deforms the rest mesh at the animation's midpoint
(``deform``: the rig) and runs the per-frame update on it (``update``: Equation 4 for
both fields and every large wrinkle, Equation 5, displacement, normals); medians of
``--repeat`` runs. The hand's sources:

- ``skeleton``: the bundled rig (linear blend skinning);
- ``file``: the hand exported as one animated glTF (``export --frames``) and read back
  with ``animation.kind = "file"`` (its skin, evaluated as glTF does);
- ``cache``: the skeleton's frames written as OBJ files, played as a point cache;
- ``targets``: two of those frames as blend-shape target files.

The ICT face (when ``--ict DIR`` names the kit): ``target_set`` (its expression set,
brow raise) and ``cache`` (frames of it written as OBJ files).

    PYTHONPATH=src .venv/bin/python benchmarks/bench_sources.py [--ict ../shared/data/ict-facekit]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def timed(s, repeat: int) -> tuple[float, float, int]:
    t = s.duration / 2
    s.deformed(t)
    s.updater.update(s.deformed(t))           # warm: compile, caches
    d, u = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        P = s.deformed(t)
        d.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        s.updater.update(P)
        u.append(time.perf_counter() - t0)
    return statistics.median(d), statistics.median(u), len(s.F)


def hand_sources(tmp: Path, repeat: int) -> list:
    from skinwrinkles.cli import main
    from skinwrinkles.io.meshes import write_obj
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session import Session
    rows = []
    base = Session(load_scene("hand"), size=64)
    rows.append(("hand", "skeleton", *timed(base, repeat)))
    main(["export", "hand", "--out", str(tmp / "exp"), "--frames", "9", "--size", "64", "--quiet"])
    text = (ROOT / "src" / "skinwrinkles" / "scenes" / "hand.toml").read_text()
    head = text.split("[part]")[0]
    rest = text.split("[mapping]", 1)[1].split("[animation]")[0]
    file_rest = rest.replace("\nrefine = true", "\nrefine = false")   # the glTF is refined

    def scene(part: str, anim: str, name: str, mapping: str = "") -> Path:
        p = tmp / f"{name}.toml"
        src = file_rest if name == "file" else rest
        body = ("[mapping]" + src) if not mapping else (
            mapping + "\n[[field]]" + src.split("[[field]]", 1)[1])
        p.write_text(head + part + body + anim)
        return p
    # file: our animated glTF, its own skin; the rest mesh is the exported (refined) one
    p = scene(f'[part]\nmesh = "{tmp / "exp" / "wrinkled.glb"}"\nunit = "m"\n',
              '[animation]\nkind = "file"\nframes = 9\n', "file",
              mapping='[mapping]\nmethod = "uv"\n')
    try:
        rows.append(("hand", "file (glTF skin)", *timed(Session(load_scene(p), size=64), repeat)))
    except Exception as e:  # noqa: BLE001 (a benchmark reports and goes on)
        print(f"file: {type(e).__name__}: {e}")
    # cache and targets: the bundled hand's own mesh in frames
    (tmp / "frames").mkdir()
    # the body with its texture coordinates, posed by its skeleton, as another tool writes it
    from skinwrinkles.motion.animation import rig_of, sample
    body_rig = rig_of(base.scene.animation, base.body.part)
    write_obj(tmp / "hand.obj", base.body.V, base.body.F, UV=base.uv0)
    for i, t in enumerate(np.linspace(0, base.duration, 5)):
        key = sample(base.keys, float(t), base.scene.animation.interpolation)
        write_obj(tmp / "frames" / f"f_{i:04d}.obj", body_rig(key), base.body.F, UV=base.uv0)
    p = scene(f'[part]\nmesh = "{tmp / "hand.obj"}"\n',
              f'[animation]\nkind = "cache"\ncache = "{tmp / "frames" / "f_####.obj"}"\n'
              'frames = 5\n', "cache", mapping='[mapping]\nmethod = "uv"\n')
    rows.append(("hand", "cache (5 OBJ files)", *timed(Session(load_scene(p), size=64), repeat)))
    p = scene(f'[part]\nmesh = "{tmp / "hand.obj"}"\n',
              f'[animation]\nkind = "blendshapes"\ntargets = {{ a = "{tmp / "frames" / "f_0001.obj"}",'
              f' b = "{tmp / "frames" / "f_0002.obj"}" }}\n'
              '[[animation.keyframes]]\ntime = 0.0\n[[animation.keyframes]]\ntime = 1.0\n'
              'shapes = { a = 0.5, b = 0.5 }\n', "targets", mapping='[mapping]\nmethod = "uv"\n')
    rows.append(("hand", "targets (2 OBJ files)", *timed(Session(load_scene(p), size=64), repeat)))
    return rows


def ict_sources(ict: Path, tmp: Path, repeat: int) -> list:
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session import Session
    text = (ROOT / "examples" / "ict_head.toml").read_text().split("[animation]")[0]
    text = text.replace('mesh = "../../shared/data/ict-facekit/generic_neutral_mesh.obj.gz"',
                        f'mesh = "{ict / "generic_neutral_mesh.obj.gz"}"')
    p = tmp / "ict.toml"
    p.write_text(text + f'\n[animation]\nkind = "blendshapes"\ntarget_set = '
                        f'"{ict / "expressions.npz"}"\npreset = "brow_raise"\nframes = 3\n')
    return [("ICT face", "target_set (53 shapes)", *timed(Session(load_scene(p), size=64), repeat))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--ict", default="")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rows = hand_sources(tmp, a.repeat)
        if a.ict:
            rows += ict_sources(Path(a.ict), tmp, a.repeat)
    print(f"{'mesh':10} {'source':26} {'triangles':>9} {'deform ms':>10} {'update ms':>10}")
    for mesh, src, d, u, n in rows:
        print(f"{mesh:10} {src:26} {n:9,} {1e3 * d:10.3f} {1e3 * u:10.3f}")


if __name__ == "__main__":
    main()
