"""Motion from files: blend-shape targets as mesh files, and point caches (one file per frame).

Shrinkage (Equation 4) of a uniformly squeezed sheet is exact whatever the source,
a cache plays its files at k / fps and blends linearly between them, and every
refusal names what would work instead.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from skinwrinkles.cli import main
from skinwrinkles.core.errors import SceneError
from skinwrinkles.motion.animation import CacheRig, Keyframe, point_cache_files, rig_of, AnimationSpec
from skinwrinkles.scene import load_scene
from skinwrinkles.session import Session

from test_bad_inputs import FIELDS, grid, obj_text


def write_scene(tmp_path, animation: str, size: int = 32):
    (tmp_path / "s.toml").write_text(
        f'[scene]\nname = "t"\n[part]\nmesh = "m.obj"\n[mapping]\nmethod = "planar"\n'
        f"{FIELDS}\n[fine]\nsize = {size}\n{animation}\n")
    return tmp_path / "s.toml"


def squeezed(V, k):
    """The sheet squeezed along x by the factor k about its centre (z kept)."""
    W = V.copy()
    c = V[:, 0].mean()
    W[:, 0] = c + k * (V[:, 0] - c)
    return W


@pytest.fixture
def sheet(tmp_path):
    V, F, UV = grid(8)
    (tmp_path / "m.obj").write_text(obj_text(V, F, UV))
    return tmp_path, V, F, UV


def test_cache_files_in_frame_order(tmp_path):
    for k in (10, 2, 1):
        (tmp_path / f"f_{k:04d}.obj").write_text("")
    (tmp_path / "f_x.obj").write_text("")
    got = point_cache_files("f_####.obj", tmp_path)
    assert [p.name for p in got] == ["f_0001.obj", "f_0002.obj", "f_0010.obj"]
    with pytest.raises(SceneError, match="no file matches"):
        point_cache_files("g_####.obj", tmp_path)
    with pytest.raises(SceneError, match="no #"):
        point_cache_files("f.obj", tmp_path)


def test_cache_rig_plays_files_linearly():
    deltas = [np.full((2, 3), float(k)) for k in range(4)]
    rig = CacheRig(np.zeros((2, 3)), lambda k: deltas[k], 4, 24.0)
    assert [k.time for k in rig.keyframes(None)] == [k / 24.0 for k in range(4)]
    for k in range(4):
        np.testing.assert_array_equal(rig(Keyframe(k / 24.0)), deltas[k])
    np.testing.assert_allclose(rig(Keyframe(2.25 / 24.0)), np.full((2, 3), 2.25))
    np.testing.assert_array_equal(rig(Keyframe(10.0)), deltas[3])     # held at the ends


def test_point_cache_drives_the_session(sheet):
    tmp, V, F, UV = sheet
    (tmp / "frames").mkdir()
    ks = [1.0, 0.9, 0.8]
    for i, k in enumerate(ks):
        (tmp / "frames" / f"frame_{i:04d}.obj").write_text(obj_text(squeezed(V, k), F, UV))
    scene = load_scene(write_scene(tmp, '[animation]\nkind = "cache"\n'
                                        'cache = "frames/frame_####.obj"\nfps = 24.0\nframes = 3\n'))
    s = Session(scene, size=32)
    times = s.times()
    np.testing.assert_allclose(times, [0, 1 / 24, 2 / 24])
    for t, k in zip(times, ks):
        np.testing.assert_allclose(s.deformed(t), squeezed(V, k), atol=1e-9)
    mid = s.deformed(1.5 / 24)
    np.testing.assert_allclose(mid, 0.5 * (squeezed(V, 0.9) + squeezed(V, 0.8)), atol=1e-9)


def test_target_files_mix_by_weight_and_shrinkage_is_exact(tmp_path):
    V, F, UV = grid(8)
    V[:, 2] = 0.0                                     # flat: the planar map is exact
    (tmp_path / "m.obj").write_text(obj_text(V, F, UV))
    (tmp_path / "squeeze.obj").write_text(obj_text(squeezed(V, 0.8), F, UV))
    scene = load_scene(write_scene(
        tmp_path, '[animation]\nkind = "blendshapes"\ntargets = { squeeze = "squeeze.obj" }\n'
                  '[[animation.keyframes]]\ntime = 0.0\n'
                  '[[animation.keyframes]]\ntime = 1.0\nshapes = { squeeze = 0.5 }\n'))
    s = Session(scene, size=32)
    np.testing.assert_allclose(s.deformed(1.0), squeezed(V, 0.9), atol=1e-9)
    # Equation 4 computed independently, vertex by vertex (docs/equations.md): the
    # ray from v1 across the wrinkle (d turned by 90 degrees) enters triangle
    # v1 v2 v3 with dp = a e2 + b e3; edges scaled by t2, t3 give s = 1 - 1 / (w2 / t2
    # + w3 / t3), averaged over dp and -dp
    st = s.state(1.0)
    P = s.deformed(1.0)
    for field, s_fine in zip(s.mesh_fields, st.s_fine):
        np.testing.assert_allclose(s_fine, eq4_by_hand(s.V, P, s.F, s.UV, field), atol=1e-9)
        assert np.median(s_fine) > 0.01


def eq4_by_hand(V, P, F, UV, field):
    out = np.zeros(len(V))
    for v in range(len(V)):
        d = field[v]
        if np.hypot(*d) < 1e-12:
            continue
        dp = np.array([-d[1], d[0]]) / np.hypot(*d)
        got = []
        for ray in (dp, -dp):
            for f in F:
                if v not in f:
                    continue
                k = list(f).index(v)
                v2, v3 = f[(k + 1) % 3], f[(k + 2) % 3]
                E = np.c_[UV[v2] - UV[v], UV[v3] - UV[v]]
                a, b = np.linalg.solve(E, ray)
                if a < -1e-9 or b < -1e-9:
                    continue
                t2 = np.linalg.norm(P[v2] - P[v]) / np.linalg.norm(V[v2] - V[v])
                t3 = np.linalg.norm(P[v3] - P[v]) / np.linalg.norm(V[v3] - V[v])
                w2, w3 = a / (a + b), b / (a + b)
                got.append(1.0 - 1.0 / (w2 / t2 + w3 / t3))
                break
        out[v] = np.mean(got) if got else 0.0
    return out


@pytest.mark.parametrize("animation, needle", [
    ('[animation]\nkind = "skeleton"\npreset = "fist"\n', 'kind = "cache"'),
    ('[animation]\nkind = "muscles"\npreset = "smile"\n', 'kind = "blendshapes" with animation.targets'),
    ('[animation]\nkind = "blendshapes"\npreset = "smile"\n', "animation.targets"),
])
def test_refusals_name_what_works(sheet, capsys, animation, needle):
    tmp, *_ = sheet
    p = write_scene(tmp, animation)
    code = main(["animate", str(p), "--out", str(tmp / "out"), "--frames", "2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "Traceback" not in err[0]
    assert needle in err[0]
    assert 'use kind = "none"' not in err[0]


def test_a_pose_of_another_mesh_is_one_line(sheet, capsys):
    tmp, V, F, UV = sheet
    V2, F2, UV2 = grid(6)
    (tmp / "other.obj").write_text(obj_text(V2, F2, UV2))
    p = write_scene(tmp, '[animation]\nkind = "blendshapes"\ntargets = { a = "other.obj" }\n'
                         '[[animation.keyframes]]\ntime = 0.0\nshapes = { a = 1.0 }\n')
    code = main(["animate", str(p), "--out", str(tmp / "out"), "--frames", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1
    assert "other.obj" in err[0] and "animation.targets.a" in err[0] and "36 vertices" in err[0]


def test_animate_writes_the_cache_frames(sheet):
    tmp, V, F, UV = sheet
    (tmp / "frames").mkdir()
    for i, k in enumerate([1.0, 0.85]):
        (tmp / "frames" / f"frame_{i}.obj").write_text(obj_text(squeezed(V, k), F, UV))
    p = write_scene(tmp, '[animation]\nkind = "cache"\ncache = "frames/frame_#.obj"\nframes = 2\n')
    assert main(["animate", str(p), "--out", str(tmp / "out"), "--frames", "2"]) == 0
    rec = json.loads((tmp / "out" / "animate.json").read_text())
    frames = rec["per_frame"]
    assert rec["kind"] == "cache" and rec["frames"] == 2
    assert [round(f["time_s"], 9) for f in frames] == [0.0, round(1 / 24, 9)]
    # the fields run at +-30 degrees to u: the squeeze along x shortens both
    assert abs(frames[0]["s_fine_1"][1]) < 1e-12
    assert frames[1]["s_fine_1"][1] > 0.05 and frames[1]["s_fine_2"][1] > 0.05
    assert (tmp / "out" / "frame_0001.obj").is_file()


# ------------------------------------------------------------------ rig-free faces

def test_landmark_muscles_match_the_bundled_placement():
    """On the bundled face, muscles placed from its landmarks move it as the bundled rig does."""
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.motion.muscles import (LandmarkMuscleRig, MuscleRig, face_landmark_points)
    face = load_part("face")
    pts = face_landmark_points(face.V, face.groups, face.meta)
    rig = LandmarkMuscleRig(face.V, pts)
    ref = MuscleRig.of_part(face)
    assert rig.names == ref.names
    for name in ref.names:        # the face's own axes lean 6 degrees from the part's y
        want, got = ref({name: 1.0}) - face.V, rig({name: 1.0}) - face.V
        corr = (want * got).sum() / np.sqrt((want ** 2).sum() * (got ** 2).sum())
        assert corr > 0.85, name
        assert abs(np.abs(got).max() / np.abs(want).max() - 1.0) < 0.2, name


def test_landmark_muscles_follow_the_face_wherever_it_stands():
    """A face turned and moved in its file (z up, metres away) moves the same way, turned."""
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.motion.muscles import LandmarkMuscleRig, face_landmark_points
    face = load_part("face")
    pts = face_landmark_points(face.V, face.groups, face.meta)
    c, s_ = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    o = np.array([400.0, -120.0, 35.0])
    W = face.V @ R.T + o
    acts = {"frontalis_outer_R": 1.0, "orbicularis_oris": 0.6}
    a = LandmarkMuscleRig(face.V, pts)(acts)
    b = LandmarkMuscleRig(W, {k: v @ R.T + o for k, v in pts.items()})(acts)
    np.testing.assert_allclose(b, a @ R.T + o, atol=1e-6)


def test_muscles_on_a_mesh_file_by_landmarks(tmp_path, capsys):
    from skinwrinkles.io.meshes import write_obj
    from skinwrinkles.mesh.parts import load_part
    from skinwrinkles.motion.muscles import face_landmark_points
    face = load_part("face")
    write_obj(tmp_path / "m.obj", face.V / 10.0, face.F, UV=face.UV)        # centimetres
    pts = face_landmark_points(face.V, face.groups, face.meta)
    lm = ", ".join(f"{k} = [{', '.join(repr(float(c) / 10.0) for c in v)}]" for k, v in pts.items())
    (tmp_path / "s.toml").write_text(
        '[scene]\nname = "t"\n[part]\nmesh = "m.obj"\nunit = "cm"\n'
        '[mapping]\nmethod = "planar"\naxis = [0.0, 0.0, 1.0]\nup = [0.0, 1.0, 0.0]\n'
        'minimize = "harmonic"\nweights = "mean_value"\nconvexify = 1.0\n' + FIELDS + "\n[fine]\nsize = 32\n"
        f'[animation]\nkind = "muscles"\npreset = "brow_raise"\nlandmarks = {{ {lm} }}\n')
    s = Session(load_scene(tmp_path / "s.toml"), size=32)
    peak = s.deformed(s.duration / 2)
    lift = (peak - s.V)[:, 1]
    assert lift.max() > 1.0                       # the brows go up (mm)
    # without landmarks: one line saying what to give
    (tmp_path / "s2.toml").write_text((tmp_path / "s.toml").read_text().split("landmarks")[0])
    code = main(["animate", str(tmp_path / "s2.toml"), "--out", str(tmp_path / "o"), "--frames", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "animation.landmarks" in err[0]
