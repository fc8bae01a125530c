"""Waters' muscles and blend shapes: the zone of influence, and the forehead under a brow raise."""

from pathlib import Path

import numpy as np
import pytest

from skinwrinkles.motion.blendshapes import apply_shapes
from skinwrinkles.core.errors import SceneError
from skinwrinkles.motion.muscles import Muscle, MuscleRig, apply_muscles, muscle_displacement
from skinwrinkles.dynamics.shrinkage import shrinkage, texture_direction

ICT_FOLDER = Path(__file__).resolve().parents[2] / "shared" / "data" / "ict-facekit"


def linear():
    return Muscle("m", "linear", head=[0, 0, 0], tail=[0, -20, 0], omega=30, fall=1.5, pull=5)


def test_linear_zone_and_falloff():
    m = linear()
    pts = np.array([[0, 0, 0],            # the head: fixed
                    [0, -20, 0],          # the insertion: the largest pull
                    [0, -10, 0],          # half way
                    [0, -29.9, 0],        # just inside Rf = 30
                    [0, -31, 0],          # past Rf
                    [15, -15, 0],         # 45 degrees off the axis: outside omega
                    [0, 20, 0]], float)   # behind the head
    d = muscle_displacement(pts, m, 1.0)
    np.testing.assert_array_equal(d[[0, 4, 5, 6]], 0.0)
    np.testing.assert_allclose(d[1], [0, 5, 0], atol=1e-12)     # towards the head, full pull
    assert 0 < d[2, 1] < 5 and 0 < d[3, 1] < 0.1
    # the pull is largest at the insertion along the axis
    ys = -np.linspace(0.5, 29.5, 59)
    mag = np.linalg.norm(muscle_displacement(np.c_[np.zeros(59), ys, np.zeros(59)], m, 1.0), axis=1)
    assert abs(ys[np.argmax(mag)] + 20) <= 0.5
    # continuous at the zone's edge, proportional to the activation
    a = np.radians(29.99)
    edge = muscle_displacement(np.array([[20 * np.sin(a), -20 * np.cos(a), 0]]), m, 1.0)
    assert np.linalg.norm(edge) < 1e-2
    np.testing.assert_allclose(muscle_displacement(pts, m, 0.3), 0.3 * d, atol=1e-12)


def test_linear_moves_towards_head():
    m = linear()
    rng = np.random.default_rng(0)
    P = rng.uniform(-15, 15, (400, 3)) + [0, -15, 0]
    d = muscle_displacement(P, m, 1.0)
    moved = np.linalg.norm(d, axis=1) > 0
    assert moved.sum() > 50
    # parallel to (head - p)
    cos = np.einsum("ij,ij->i", d[moved], -P[moved]) / (
        np.linalg.norm(d[moved], axis=1) * np.linalg.norm(P[moved], axis=1))
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)


def test_sphincter_pulls_to_centre():
    m = Muscle("o", "sphincter", head=[0, 0, 0], tail=[1, 0, 0], a=20, b=10, pull=0.3)
    P = np.array([[0, 0, 0], [10, 0, 0], [0, 5, 0], [25, 0, 0], [0, 11, 0]], float)
    d = muscle_displacement(P, m, 1.0)
    np.testing.assert_array_equal(d[[0, 3, 4]], 0.0)
    np.testing.assert_allclose(d[1], [-0.3 * 0.5 * 10, 0, 0], atol=1e-12)
    np.testing.assert_allclose(d[2], [0, -0.3 * 0.5 * 5, 0], atol=1e-12)


def test_bad_muscles():
    with pytest.raises(ValueError):
        Muscle("x", "linear", head=[0, 0, 0], tail=[0, 0, 0])
    with pytest.raises(ValueError):
        Muscle("x", "sphincter", head=[0, 0, 0], tail=[1, 0, 0])
    with pytest.raises(SceneError) as e:
        apply_muscles(np.zeros((3, 3)), [linear()], {"n": 1.0})
    assert "'n'" in str(e.value)


# ----------------------------------------------------------------- the bundled face

@pytest.fixture(scope="module")
def face():
    from skinwrinkles.mesh.parts import load_part
    p = load_part("face")
    xy = p.V[:, :2]
    uv = (xy - xy.min(0)) / (xy.max(0) - xy.min(0)).max()   # front view: fine for the forehead
    horiz = texture_direction(p.V, p.F, uv, [1.0, 0.0, 0.0])
    return p, uv, horiz


def _brow_band(p):
    """The lower forehead just above the brows: 20 to 45 mm above the eyes, facing forward."""
    eye_y = 0.5 * (p.meta["eye_left"][1] + p.meta["eye_right"][1])
    return ((p.V[:, 1] > eye_y + 20) & (p.V[:, 1] < eye_y + 45) & (np.abs(p.V[:, 0]) < 45)
            & (p.V[:, 2] > 120))


def test_default_muscles_are_placed(face):
    p, _, _ = face
    rig = MuscleRig.of_part(p)
    want = {f"{m}_{s}" for m in ("frontalis_inner", "frontalis_outer", "corrugator",
                                 "zygomatic_major", "levator_labii", "orbicularis_oculi")
            for s in "LR"} | {"orbicularis_oris"}
    assert set(rig.names) == want
    by = {m.name: m for m in rig.muscles}
    # left muscles on the face's left (+x), frontalis pulling up, zygomatic towards the cheekbone
    assert by["frontalis_inner_L"].tail[0] > 0 and by["frontalis_inner_R"].tail[0] < 0
    assert by["frontalis_outer_L"].head[1] > by["frontalis_outer_L"].tail[1]
    z = by["zygomatic_major_L"]
    assert z.head[1] > z.tail[1] and z.head[0] > z.tail[0]


def test_muscle_brow_raise_shrinks_forehead_across_horizontal_wrinkles(face):
    p, uv, horiz = face
    rig = MuscleRig.of_part(p)
    acts = {f"frontalis_{k}_{s}": 1.0 for k in ("inner", "outer") for s in "LR"}
    Vd = rig(acts)
    fh = p.groups["forehead"]
    assert np.mean(Vd[fh, 1] - p.V[fh, 1]) > 1.0                 # the forehead goes up
    s = shrinkage(uv, p.F, p.V, Vd, horiz)
    assert np.median(s[fh]) > 0.05 and np.mean(s[fh] > 0) > 0.6
    # the same skin, measured along the wrinkles (vertical ones), shrinks much less
    vert = texture_direction(p.V, p.F, uv, [0.0, 1.0, 0.0])
    sv = shrinkage(uv, p.F, p.V, Vd, vert)
    assert np.median(sv[fh]) < 0.5 * np.median(s[fh])


def test_muscle_smile_and_frown(face):
    p, _, _ = face
    rig = MuscleRig.of_part(p)
    mouth = np.asarray(p.meta["mouth"])
    corner = np.argmin(np.linalg.norm(p.V - (mouth + [25, 0, 0]), axis=1))
    Vs = rig({"zygomatic_major_L": 1.0})
    assert Vs[corner, 1] > p.V[corner, 1] + 0.5 and Vs[corner, 0] > p.V[corner, 0]
    Vf = rig({"corrugator_L": 1.0, "corrugator_R": 1.0})
    band = _brow_band(p) & (np.abs(p.V[:, 0]) > 10) & (np.abs(p.V[:, 0]) < 30)
    moved = np.linalg.norm(Vf - p.V, axis=1) > 0.1
    sel = band & moved
    assert sel.sum() > 3
    assert np.all(np.abs(Vf[sel, 0]) < np.abs(p.V[sel, 0]))    # brows drawn to the midline


def test_makehuman_brow_units_shrink_lower_forehead(face):
    """MakeHuman's eyebrows-*-up units move the brows and the forehead just above them
    (the upper forehead stays put): there s > 0 for horizontal wrinkles."""
    p, uv, horiz = face
    Vd = apply_shapes(p.V, p.targets, {"eyebrows-left-up": 1.0, "eyebrows-right-up": 1.0})
    s = shrinkage(uv, p.F, p.V, Vd, horiz)
    band = _brow_band(p) & (np.linalg.norm(Vd - p.V, axis=1) > 0.05)
    assert band.sum() >= 10
    assert s[band].mean() > 0.05 and np.mean(s[band] > 0) > 0.6


def test_ict_brow_raise_shrinks_forehead():
    from skinwrinkles.mesh.ict import brow_raise, load_ict
    V, F, shapes, _ = load_ict()
    xy = V[:, :2]
    uv = (xy - xy.min(0)) / (xy.max(0) - xy.min(0)).max()
    s = shrinkage(uv, F, V, V + brow_raise(shapes), texture_direction(V, F, uv, [1.0, 0, 0]))
    upper = V[:, 1] > np.percentile(V[:, 1], 40)
    assert np.median(s[upper]) > 0.05 and np.mean(s[upper] > 0) > 0.6


@pytest.mark.skipif(not (ICT_FOLDER / "generic_neutral_mesh.obj.gz").is_file(),
                    reason="ICT-FaceKit folder not present")
def test_ict_full_folder_brow_raise():
    from skinwrinkles.mesh.ict import BROW_RAISE, load_ict_full
    V, F, shapes, _ = load_ict_full(ICT_FOLDER, shapes=tuple(BROW_RAISE), face_only=True)
    Vd = apply_shapes(V, shapes, {n: 1.0 for n in BROW_RAISE})
    moved = np.linalg.norm(Vd - V, axis=1)
    fore = (moved > 2.0) & (V[:, 1] > np.percentile(V[:, 1], 75))
    xy = V[:, :2]
    uv = (xy - xy.min(0)) / (xy.max(0) - xy.min(0)).max()
    s = shrinkage(uv, F, V, Vd, texture_direction(V, F, uv, [1.0, 0, 0]))
    assert fore.sum() > 50
    assert np.median(s[fore]) > 0.02


def test_apply_shapes_names():
    V = np.zeros((4, 3))
    t = {"eyebrows-left-up": np.ones((4, 3))}
    np.testing.assert_allclose(apply_shapes(V, t, {"eyebrows-left-up": 0.5}), 0.5)
    with pytest.raises(SceneError) as e:
        apply_shapes(V, t, {"eyebrows-left-upp": 1.0})
    assert "eyebrows-left-up" in str(e.value)
