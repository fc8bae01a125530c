"""A glTF's own motion drives the wrinkles: skins, morph targets, animations (kind = "file").

The files are written here with pygltflib from known geometry: a strip (a finger
lying in the xy plane) with two joints whose second bends it in its plane, and
two morph targets; tests/test_blender.py does the same with files written by
Blender's own exporter.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skinwrinkles.cli import main
from skinwrinkles.motion.gltf_motion import read_gltf_motion
from skinwrinkles.scene import load_scene
from skinwrinkles.session import Session

pygltflib = pytest.importorskip("pygltflib")

L, H = 0.04, 0.01       # metres: 40 x 10 mm


def strip(nx=41, ny=11):
    x, y = np.meshgrid(np.linspace(0, L, nx), np.linspace(-H / 2, H / 2, ny))
    V = np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return V, F


def write_glb(path, bend_deg=60.0, times=(0.0, 1.0, 2.0), interpolation="LINEAR"):
    gl = pygltflib
    V, F = strip()
    # joint 1 at the middle; weights blend over 10 mm around it
    w1 = np.clip((V[:, 0] - (L / 2 - 0.005)) / 0.01, 0.0, 1.0)
    J = np.zeros((len(V), 4), np.uint16)
    J[:, 1] = 1
    W = np.zeros((len(V), 4), np.float32)
    W[:, 0], W[:, 1] = 1 - w1, w1
    squeeze = np.zeros_like(V)
    squeeze[:, 0] = -0.2 * (V[:, 0] - L / 2)       # 20 % shorter along x
    stretch = -squeeze
    blob = bytearray()
    views, accs = [], []

    def add(a, kind, comp=gl.FLOAT, target=None, bounds=False):
        a = np.ascontiguousarray(a)
        while len(blob) % 4:
            blob.append(0)
        views.append(gl.BufferView(buffer=0, byteOffset=len(blob), byteLength=a.nbytes,
                                   target=target))
        blob.extend(a.tobytes())
        acc = gl.Accessor(bufferView=len(views) - 1, componentType=comp, count=len(a), type=kind)
        if bounds:
            flat = a.reshape(len(a), -1)
            acc.min, acc.max = flat.min(0).tolist(), flat.max(0).tolist()
        accs.append(acc)
        return len(accs) - 1

    pos = add(V.astype(np.float32), "VEC3", target=gl.ARRAY_BUFFER, bounds=True)
    j0 = add(J, "VEC4", gl.UNSIGNED_SHORT, gl.ARRAY_BUFFER)
    w0 = add(W, "VEC4", target=gl.ARRAY_BUFFER)
    t_sq = add(squeeze.astype(np.float32), "VEC3", target=gl.ARRAY_BUFFER, bounds=True)
    t_st = add(stretch.astype(np.float32), "VEC3", target=gl.ARRAY_BUFFER, bounds=True)
    idx = add(F.reshape(-1).astype(np.uint32), "SCALAR", gl.UNSIGNED_INT, gl.ELEMENT_ARRAY_BUFFER)
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, 0, 3] = -L / 2                       # joint 1 sits at x = L/2
    ibm_acc = add(np.transpose(ibm, (0, 2, 1)).reshape(2, 16).astype(np.float32), "MAT4")
    t = np.asarray(times, np.float32)
    t_acc = add(t, "SCALAR", bounds=True)
    angles = np.array([0.0, bend_deg, 0.0][:len(t)])
    q = Rotation.from_euler("z", angles[:, None], degrees=True).as_quat().astype(np.float32)
    if interpolation == "CUBICSPLINE":
        q = np.stack([np.zeros_like(q), q, np.zeros_like(q)], 1).reshape(-1, 4)
    r_acc = add(q, "VEC4")
    wts = np.array([[0, 0], [1, 0], [0, 1]], np.float32)[:len(t)].reshape(-1)
    wt_acc = add(wts, "SCALAR")
    g = gl.GLTF2(
        asset=gl.Asset(version="2.0"), scene=0, scenes=[gl.Scene(nodes=[0, 1])],
        nodes=[gl.Node(name="finger", mesh=0, skin=0),
               gl.Node(name="root", children=[2]),
               gl.Node(name="joint1", translation=[L / 2, 0.0, 0.0])],
        meshes=[gl.Mesh(name="finger", weights=[0.0, 0.0], extras={"targetNames": ["squeeze", "stretch"]},
                        primitives=[gl.Primitive(
                            attributes=gl.Attributes(POSITION=pos, JOINTS_0=j0, WEIGHTS_0=w0),
                            indices=idx, targets=[{"POSITION": t_sq}, {"POSITION": t_st}])])],
        skins=[gl.Skin(joints=[1, 2], inverseBindMatrices=ibm_acc)],
        animations=[gl.Animation(name="bend", samplers=[
            gl.AnimationSampler(input=t_acc, output=r_acc, interpolation=interpolation)],
            channels=[gl.AnimationChannel(sampler=0, target=gl.AnimationChannelTarget(
                node=2, path="rotation"))]),
            gl.Animation(name="shapes", samplers=[
                gl.AnimationSampler(input=t_acc, output=wt_acc, interpolation="LINEAR")],
                channels=[gl.AnimationChannel(sampler=0, target=gl.AnimationChannelTarget(
                    node=0, path="weights"))])],
        accessors=accs, bufferViews=views, buffers=[gl.Buffer(byteLength=len(blob))])
    g.set_binary_blob(bytes(blob))
    g.save(str(path))
    return V * 1000.0, F


FIELD = ('[[field]]\nname = "across"\nkind = "vector"\n[[field.vectors]]\nnear_uv = [0.5, 0.5]\n'
         'angle = 90.0\nmagnitude = 0.5\n'
         '[[field]]\nname = "b"\nkind = "vector"\n[[field.vectors]]\nnear_uv = [0.5, 0.5]\n'
         'angle = 90.0\nmagnitude = 0.5\n')


def scene(tmp_path, animation):
    (tmp_path / "s.toml").write_text(
        '[scene]\nname = "strip"\n[part]\nmesh = "f.glb"\nunit = "m"\n[mapping]\nmethod = "planar"\n'
        f'axis = [0.0, 0.0, 1.0]\nup = [0.0, 1.0, 0.0]\n{FIELD}\n[fine]\nsize = 32\n{animation}\n')
    return load_scene(tmp_path / "s.toml")


def test_reader_evaluates_the_skin_and_the_channels(tmp_path):
    V, F = write_glb(tmp_path / "f.glb")
    m = read_gltf_motion(tmp_path / "f.glb")
    assert m.clips == ["bend", "shapes"] and m.target_names == ["squeeze", "stretch"]
    assert m.joint_names == ["joint1", "root"] and m.has_skin
    np.testing.assert_allclose(m.positions(None), V, atol=1e-6)
    P = m.positions(1.0, clip=0)                         # bent by 60 degrees about z
    tip = np.argmax(V[:, 0] + 1e-3 * V[:, 1])
    c = np.array([L / 2 * 1000, 0, 0])
    want = c + Rotation.from_euler("z", 60, degrees=True).apply(V[tip] - c)
    np.testing.assert_allclose(P[tip], want, atol=1e-3)
    half = m.positions(0.5, clip=0)[tip]                # slerp: 30 degrees
    np.testing.assert_allclose(half, c + Rotation.from_euler("z", 30, degrees=True).apply(V[tip] - c),
                               atol=1e-3)
    sq = m.positions(1.0, clip=1)                        # the squeeze target at weight 1
    np.testing.assert_allclose(sq[:, 0], V[:, 0] - 0.2 * (V[:, 0] - L / 2 * 1000), atol=1e-3)


def test_cubic_spline_and_step(tmp_path):
    write_glb(tmp_path / "c.glb", interpolation="CUBICSPLINE")
    write_glb(tmp_path / "s.glb", interpolation="STEP")
    tip = None
    for name, at, deg in (("c.glb", 1.0, 60.0), ("s.glb", 0.99, 0.0), ("s.glb", 1.0, 60.0)):
        m = read_gltf_motion(tmp_path / name)
        V = m.positions(None)
        tip = np.argmax(V[:, 0] + 1e-3 * V[:, 1])
        c = np.array([L / 2 * 1000, 0, 0])
        want = c + Rotation.from_euler("z", deg, degrees=True).apply(V[tip] - c)
        np.testing.assert_allclose(m.positions(at, clip=0)[tip], want, atol=1e-3)


def test_the_files_skin_bends_the_wrinkles(tmp_path):
    """s > 0 on the inner side of the bent joint, s < 0 on the outer side."""
    write_glb(tmp_path / "f.glb")
    s = Session(scene(tmp_path, '[animation]\nkind = "file"\nclip = "bend"\nframes = 3\n'), size=32)
    assert s.rig.kind == "file" and s.duration == pytest.approx(2.0)
    st = s.state(1.0)
    V = s.V
    joint = np.abs(V[:, 0] - 20.0) < 3.0
    inner, outer = joint & (V[:, 1] > 3.0), joint & (V[:, 1] < -3.0)
    s1 = st.s_fine[0]
    assert np.median(s1[inner]) > 0.05 and np.median(s1[outer]) < -0.05
    assert abs(st.s_fine[0][np.abs(V[:, 0] - 5.0) < 2.0]).max() < 1e-6    # rigid part: none


def test_the_files_morph_targets_by_name(tmp_path):
    write_glb(tmp_path / "f.glb")
    anim = ('[animation]\nkind = "blendshapes"\n[[animation.keyframes]]\ntime = 0.0\n'
            '[[animation.keyframes]]\ntime = 1.0\nshapes = { squeeze = 1.0 }\n'
            '[[animation.keyframes]]\ntime = 2.0\nshapes = { stretch = 1.0 }\n')
    s = Session(scene(tmp_path, anim), size=32)
    mid = np.abs(s.V[:, 0] - 20.0) < 15.0
    assert np.median(s.state(1.0).s_fine[0][mid]) == pytest.approx(0.2, abs=0.02)
    assert np.median(s.state(2.0).s_fine[0][mid]) == pytest.approx(-0.2, abs=0.02)


def test_the_file_keyed_by_joint_name(tmp_path):
    write_glb(tmp_path / "f.glb")
    anim = ('[animation]\nkind = "skeleton"\n[[animation.keyframes]]\ntime = 0.0\n'
            '[[animation.keyframes]]\ntime = 1.0\nrotations = { joint1 = [0.0, 0.0, 60.0] }\n')
    s = Session(scene(tmp_path, anim), size=32)
    joint = np.abs(s.V[:, 0] - 20.0) < 3.0
    assert np.median(s.state(1.0).s_fine[0][joint & (s.V[:, 1] > 3.0)]) > 0.05


@pytest.mark.parametrize("animation, needle", [
    ('[animation]\nkind = "file"\nclip = "wave"\n', "'bend', 'shapes'"),
    ('[animation]\nkind = "skeleton"\n[[animation.keyframes]]\ntime = 0.0\n'
     'rotations = { elbow = [10.0, 0.0, 0.0] }\n', "joint1"),
])
def test_refusals_name_what_the_file_has(tmp_path, capsys, animation, needle):
    write_glb(tmp_path / "f.glb")
    scene(tmp_path, animation)
    code = main(["animate", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--frames", "2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
