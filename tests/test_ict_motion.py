"""The ICT-FaceKit head as it comes, moved by its own expression set (animation.target_set).

A brow raise (browInnerUp + browOuterUp) shrinks the forehead across its horizontal
wrinkles; Equation 4 computed here vertex by vertex, independently of the library,
agrees with the session's shrinkage to 1e-9. Needs the kit (not bundled):
$SKINWRINKLES_ICT_DIR, else ../shared/data/ict-facekit.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from skinwrinkles.scene import load_scene
from skinwrinkles.session import Session

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SKINWRINKLES_ICT_DIR") or next(
    (p for p in (ROOT.parent / "shared" / "data" / "ict-facekit",
                 Path("/work/shared/data/ict-facekit")) if p.is_dir()),
    ROOT.parent / "shared" / "data" / "ict-facekit"))
pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    not (SHARED / "expressions.npz").is_file(), reason=f"the ICT-FaceKit is not in {SHARED}")]


def eq4_at(V, P, F, UV, field, verts):
    """Equation 4 at the vertices ``verts``: the ray across the wrinkle, edges scaled."""
    faces_of = {}
    for i, f in enumerate(F):
        for v in f:
            faces_of.setdefault(int(v), []).append(i)
    out = []
    for v in verts:
        d = field[v]
        dp = np.array([-d[1], d[0]]) / np.hypot(*d)
        got = []
        for ray in (dp, -dp):
            for i in faces_of[int(v)]:
                f = list(F[i])
                k = f.index(v)
                v2, v3 = f[(k + 1) % 3], f[(k + 2) % 3]
                a, b = np.linalg.solve(np.c_[UV[v2] - UV[v], UV[v3] - UV[v]], ray)
                if a < -1e-9 or b < -1e-9:
                    continue
                t2 = np.linalg.norm(P[v2] - P[v]) / np.linalg.norm(V[v2] - V[v])
                t3 = np.linalg.norm(P[v3] - P[v]) / np.linalg.norm(V[v3] - V[v])
                got.append(1.0 - 1.0 / (a / (a + b) / t2 + b / (a + b) / t3))
                break
        out.append(np.mean(got) if got else 0.0)
    return np.array(out)


def test_brow_raise_from_the_expression_set(tmp_path):
    text = (ROOT / "examples" / "ict_head.toml").read_text()
    text = text.replace('mesh = "../../shared/data/ict-facekit/generic_neutral_mesh.obj.gz"',
                        f'mesh = "{SHARED / "generic_neutral_mesh.obj.gz"}"')
    text = text.split("[animation]")[0]
    text += (f'\n[animation]\nkind = "blendshapes"\ntarget_set = "{SHARED / "expressions.npz"}"\n'
             'preset = "brow_raise"\nframes = 3\n')
    (tmp_path / "s.toml").write_text(text)
    s = Session(load_scene(tmp_path / "s.toml"), size=128)
    assert "browInnerUp_L" in s.rig.names and len(s.rig.names) == 57      # README: "53"
    t = s.duration / 2
    P = s.deformed(t)
    st = s.state(t)
    UV, V = s.UV, s.V
    forehead = np.flatnonzero((np.abs(UV[:, 0] - 0.5) < 0.15) & (UV[:, 1] > 0.82) & (UV[:, 1] < 0.9))
    assert len(forehead) > 50
    s1 = st.s_fine[0]
    assert np.median(s1[forehead]) > 0.01           # the forehead shortens across its lines
    pick = forehead[:: max(1, len(forehead) // 150)]
    ref = eq4_at(V, P, s.F, UV, s.mesh_fields[0], pick)
    np.testing.assert_allclose(s1[pick], ref, atol=1e-9)
