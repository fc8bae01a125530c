"""Fuzzing (issue 8): random small meshes through the whole pipeline, mutated files in.

* Random small sheets (grid size, extent, jitter, relief, diagonals, mapping
  options, direction vectors, one Bezier wrinkle, a deformation) go through
  map -> direction fields -> carving -> normal map -> large wrinkles
  (refinement, displacement) -> shrinkage -> modulation; each stage either
  raises a :class:`~skinwrinkles.core.errors.SkinwrinklesError` (a user error with
  its one line) or gives finite results within their documented ranges.
* A few of them are rendered offscreen (one renderer, reused).
* A valid OBJ and a valid scene, mutated line by line (numbers changed to NaN,
  huge or negative, lines dropped, doubled or cut), load or raise MeshError /
  SceneError: never another exception.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import load_or_clear_error
from skinwrinkles.core.errors import SceneError, SkinwrinklesError


@st.composite
def sheets(draw):
    """(V, F, rng): a random small sheet that a projection along z maps one-to-one."""
    nx, ny = draw(st.integers(3, 7)), draw(st.integers(3, 7))
    w, h = draw(st.floats(2.0, 120.0)), draw(st.floats(2.0, 120.0))
    jitter = draw(st.floats(0.0, 0.3))
    relief = draw(st.floats(0.0, 0.6))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0, w, nx), np.linspace(0, h, ny))
    V = np.c_[x.ravel(), y.ravel(), np.zeros(nx * ny)]
    inner = ((x > 0) & (x < w) & (y > 0) & (y < h)).ravel()
    V[inner, 0] += rng.uniform(-jitter, jitter, inner.sum()) * w / (nx - 1)
    V[inner, 1] += rng.uniform(-jitter, jitter, inner.sum()) * h / (ny - 1)
    fx, fy, ph = rng.uniform(0.5, 3.0, 3)
    V[:, 2] = relief * min(w, h) * np.sin(fx * V[:, 0] / w * np.pi + ph) * np.cos(fy * V[:, 1] / h)
    F = []
    for i in range(ny - 1):
        for j in range(nx - 1):
            a, b, c, d = i * nx + j, i * nx + j + 1, (i + 1) * nx + j, (i + 1) * nx + j + 1
            F += [[a, b, d], [a, d, c]] if rng.random() < 0.5 else [[a, b, c], [b, d, c]]
    return V, np.array(F, np.int64), rng


def _check_field(X, n):
    assert X.shape == (n, 2) and np.isfinite(X).all()
    assert (np.linalg.norm(X, axis=1) <= 1.0 + 1e-9).all()


def run_pipeline(V, F, rng, size=32):
    """Every stage on one mesh; returns what the renderer needs, or None if a stage refused."""
    from skinwrinkles.fields.direction_field import interpolate_direction_field
    from skinwrinkles.wrinkles.furrows import FurrowParams, carve_fields, normal_map, superimpose
    from skinwrinkles.wrinkles.large_scale import LargeOptions, Wrinkle
    from skinwrinkles.wrinkles.generation import apply_large_wrinkles
    from skinwrinkles.mesh.mesh import validate_mesh
    from skinwrinkles.dynamics.modulation import modulation
    from skinwrinkles.dynamics.shrinkage import shrinkage
    from skinwrinkles.texture.space import MappingOptions, map_mesh

    n = len(V)
    validate_mesh(V, F)
    minimize = str(rng.choice(["none", "harmonic", "lscm"]))
    opt = MappingOptions(method="planar", axis=[0.0, 0.0, 1.0] if rng.random() < 0.7 else [],
                         minimize=minimize, convexify=float(rng.choice([0.0, 0.5])),
                         weights=str(rng.choice(["cotangent", "mean_value"])))
    try:
        ts = map_mesh(V, F, opt)
    except SkinwrinklesError as e:
        assert e.line()
        return None
    uv = ts.uv
    assert uv.shape == (n, 2) and np.isfinite(uv).all()
    assert uv.min() >= -1e-9 and uv.max() <= 1 + 1e-9

    fields = []
    for _ in range(2):
        k = int(rng.integers(1, 4))
        ids = rng.choice(n, size=k, replace=False)
        ang = rng.uniform(-np.pi, np.pi, k)
        mag = rng.uniform(0.0, 1.0, k)
        mag[0] = max(mag[0], 0.05)                    # all-zero fields are refused (tested)
        try:
            X = interpolate_direction_field(V, F, ids,
                                            np.c_[np.cos(ang), np.sin(ang)] * mag[:, None])
        except SkinwrinklesError as e:     # a separate piece without a vector: said so
            assert "no direction vector" in e.line()
            return None
        _check_field(X, n)
        assert np.allclose(X[ids], np.c_[np.cos(ang), np.sin(ang)] * mag[:, None])
        fields.append(X)

    heights = carve_fields(uv, F, fields, size, seed=int(rng.integers(2**31)), params=FurrowParams())
    for H in heights:
        assert H.shape == (size, size) and np.isfinite(H).all()
        assert H.min() >= 0.0 and H.max() <= 1.0
    combined = superimpose(*heights)
    nm = normal_map(combined, depth_px=float(rng.uniform(0.1, 5.0)))
    assert np.isfinite(nm).all() and nm.min() >= 0.0 and nm.max() <= 1.0

    control = rng.uniform(0.0, 1.0, (4, 2)).tolist()
    extent = float(np.ptp(V, axis=0).max())
    w = Wrinkle(control=control, depth=float(rng.uniform(0.05, 0.1) * extent),
                width=float(rng.uniform(0.02, 0.1) * extent), r=float(rng.uniform(0, 1)))
    w.validate()
    large = LargeOptions(wrinkles=[w], max_triangles=100_000)
    try:
        res = apply_large_wrinkles(V, F, uv, large)
    except SkinwrinklesError as e:                    # a refinement too large is refused
        assert e.line()
        return None
    assert np.isfinite(res.V).all() and np.isfinite(res.wrinkled).all()
    assert np.isfinite(res.UV).all() and res.F.max() < len(res.V)
    # vertices move along their normals by at most d (S(0) = -d is the deepest point)
    moved = np.linalg.norm(res.wrinkled - res.V, axis=1)
    assert moved.max() <= w.depth * (1 + 1e-6)

    deformed = V * rng.uniform(0.7, 1.3, 3)
    s = shrinkage(uv, F, V, deformed, fields[0])
    assert s.shape == (n,) and np.isfinite(s).all() and (s <= 1.0 + 1e-9).all()
    M = modulation(s, r=float(rng.uniform(0, 1)))
    assert np.isfinite(M).all() and M.min() >= 0.0 and M.max() <= 1.0 + 1e-9
    assert np.allclose(shrinkage(uv, F, V, V, fields[0]), 0.0, atol=1e-9)   # at rest: s = 0
    return res, heights


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sheet=sheets(), holes=st.sampled_from([0.0, 0.0, 0.2, 0.4]))
def test_random_meshes_through_the_pipeline(sheet, holes):
    V, F, rng = sheet
    F = F[rng.random(len(F)) >= holes]     # some with holes, pieces and unused vertices
    if len(F):
        run_pipeline(V, F, rng)


@pytest.fixture(scope="module")
def renderer():
    try:
        from skinwrinkles.render.renderer import Renderer
        r = Renderer(size=64)
    except Exception as e:  # no EGL on this machine
        pytest.skip(f"no offscreen OpenGL: {e}")
    yield r
    r.release()


@settings(max_examples=4, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(sheet=sheets())
def test_random_meshes_render(sheet, renderer):
    from skinwrinkles.wrinkles.large_scale import vertex_normals
    from skinwrinkles.render.renderer import RenderParams, render_offscreen
    V, F, rng = sheet
    out = run_pipeline(V, F, rng)
    if out is None:
        return
    res, heights = out
    img = render_offscreen(res.wrinkled, res.F, res.UV, heights[0], heights[1],
                           N=vertex_normals(res.wrinkled, res.F),
                           params=RenderParams(size=64), renderer=renderer)
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    assert img.std() > 0                              # the skin is in the picture


# ----------------------------------------------------------------------------- mutated files

def _good_obj() -> list[str]:
    x, y = np.meshgrid(np.arange(4.0), np.arange(4.0))
    lines = [f"v {a} {b} {0.1 * a * b}" for a, b in zip(x.ravel(), y.ravel())]
    lines += [f"vt {a / 3} {b / 3}" for a, b in zip(x.ravel(), y.ravel())]
    for i in range(3):
        for j in range(3):
            a = i * 4 + j + 1
            lines += [f"f {a}/{a} {a + 1}/{a + 1} {a + 5}/{a + 5}",
                      f"f {a}/{a} {a + 5}/{a + 5} {a + 4}/{a + 4}"]
    return lines


_numbers = st.sampled_from(["nan", "inf", "-inf", "1e308", "-1e308", "0", "-1", "17", "99",
                            "1.5", "", "x", "1/2/3", "-0", "1e-320"])


@st.composite
def mutations(draw, lines):
    out = list(lines)
    for _ in range(draw(st.integers(1, 4))):
        k = draw(st.integers(0, len(out) - 1)) if out else 0
        op = draw(st.sampled_from(["number", "drop", "double", "cut", "swap"]))
        if not out:
            break
        if op == "number":
            toks = out[k].split()
            if len(toks) > 1:
                toks[draw(st.integers(1, len(toks) - 1))] = draw(_numbers)
                out[k] = " ".join(toks)
        elif op == "drop":
            del out[k]
        elif op == "double":
            out.insert(k, out[k])
        elif op == "cut":
            out[k] = out[k][:draw(st.integers(0, len(out[k])))]
        else:
            j = draw(st.integers(0, len(out) - 1))
            out[k], out[j] = out[j], out[k]
    return out


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=mutations(_good_obj()))
def test_mutated_obj_loads_or_raises_mesh_error(tmp_path, lines):
    p = tmp_path / "mutant.obj"
    p.write_text("\n".join(lines) + "\n")
    m = load_or_clear_error(p)
    if m is None:
        return
    if m.UV is not None:
        assert m.UV.shape == (len(m.V), 2)


_SCENE = """[scene]
name = "fuzz"
seed = 3
[part]
bundled = "hand"
[mapping]
method = "planar"
minimize = "harmonic"
margin = 0.03
[[field]]
name = "a"
[[field.vectors]]
near_uv = [0.5, 0.5]
angle = 30.0
magnitude = 0.5
[fine]
size = 64
d_min = 3.0
[[large.wrinkles]]
name = "w"
control = [[0.2, 0.5], [0.4, 0.5], [0.6, 0.5], [0.8, 0.5]]
depth = 1.0
width = 1.0
[animation]
kind = "skeleton"
preset = "fist"
frames = 2
""".splitlines()


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=mutations(_SCENE))
def test_mutated_scene_loads_or_raises_scene_error(tmp_path, lines):
    from skinwrinkles.scene import load_scene
    p = tmp_path / "mutant.toml"
    p.write_text("\n".join(lines) + "\n")
    try:
        load_scene(p)
    except SceneError as e:
        assert "mutant.toml" in e.line()


def _furrow_params():
    """Any FurrowParams the scene loader accepts (every field within its declared range)."""
    import dataclasses
    import typing

    from skinwrinkles.wrinkles.furrows import FurrowParams
    hints = typing.get_type_hints(FurrowParams)
    fields = {}
    for f in dataclasses.fields(FurrowParams):
        m, tp = f.metadata, hints[f.name]
        if f.name == "size":
            continue
        if m.get("choices"):
            fields[f.name] = st.sampled_from(m["choices"])
        elif tp is float:
            fields[f.name] = st.floats(m["lo"], m["hi"])
        elif tp is int:
            fields[f.name] = st.integers(m["lo"], min(m["hi"], 10**5))
    return st.fixed_dictionaries(fields)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sheet=sheets(), p=_furrow_params())
def test_any_valid_furrow_parameters_carve_finite_heights(sheet, p):
    """Equation 1's coefficients anywhere in their ranges: heights stay finite, in [0, 1]."""
    from skinwrinkles.fields.direction_field import interpolate_direction_field
    from skinwrinkles.wrinkles.furrows import FurrowParams, carve_fields
    from skinwrinkles.texture.space import MappingOptions, map_mesh
    V, F, rng = sheet
    fp = FurrowParams(size=32, **p)
    try:
        fp.validate()
    except ValueError:      # a cross-field rule; the scene loader says which (tested there)
        return
    ts = map_mesh(V, F, MappingOptions(method="planar", axis=[0.0, 0.0, 1.0], minimize="none"))
    X = interpolate_direction_field(V, F, [0], [[0.5, 0.2]])
    for H in carve_fields(ts.uv, F, [X, X[:, ::-1]], 32, seed=1, params=fp, V=V):
        assert np.isfinite(H).all() and H.min() >= 0.0 and H.max() <= 1.0


@settings(max_examples=4, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(sheet=sheets())
def test_random_mesh_files_through_the_commands(sheet, tmp_path_factory):
    """A random sheet as an OBJ with a scene: map, fine, large and render exit 0 or with a
    documented code and one line; never a traceback."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        from test_bad_inputs import obj_text, run_cli, scene_text, vec, wrinkle
    finally:
        sys.path.pop(0)
    V, F, rng = sheet
    d = tmp_path_factory.mktemp("cmd")
    (d / "m.obj").write_text(obj_text(V, F))
    ids = rng.choice(len(V), 2, replace=False)
    fields = "".join(f'[[field]]\nname = "f{k}"\n'
                     + vec(f"vertex = {int(ids[k])}", f"angle = {rng.uniform(-180, 180):.1f}",
                           round(float(rng.uniform(0.1, 1.0)), 3)) for k in range(2))
    c = np.round(rng.uniform(0.05, 0.95, (4, 2)), 3).tolist()
    extent = float(np.ptp(V, axis=0).max())
    extra = wrinkle(str(c), d=round(0.05 * extent, 3), w=round(0.05 * extent, 3))
    (d / "s.toml").write_text(scene_text(mapping='method = "planar"\naxis = [0.0, 0.0, 1.0]',
                                         fields=fields, extra=extra, size=32))
    for argv in (["map", "--no-pictures"], ["fine", "--quiet"], ["large", "--edits", "1"],
                 ["render", "--frames", "1", "--size", "32", "--no-video"]):
        code, out, err = run_cli([argv[0], str(d / "s.toml"), "--out", str(d / argv[0]),
                                  *argv[1:]])
        assert "Traceback" not in err, err
        assert code in (0, 2, 3, 4), (argv, code, err)
        if code:
            assert sum(": error:" in l for l in err.splitlines()) == 1, err


@st.composite
def tubes(draw):
    """(V, F, rng): an open tube, tapered and twisted, long or short and wide."""
    na, nl = draw(st.integers(5, 14)), draw(st.integers(2, 8))
    r, length = draw(st.floats(3.0, 40.0)), draw(st.floats(5.0, 150.0))
    taper, twist = draw(st.floats(0.3, 1.0)), draw(st.floats(-0.5, 0.5))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    t = np.repeat(np.linspace(0, 1, nl), na)
    a = np.tile(2 * np.pi * np.arange(na) / na, nl) + twist * t
    rr = r * (1 - (1 - taper) * t)
    V = np.c_[rr * np.cos(a), rr * np.sin(a), length * t]
    F = []
    for i in range(nl - 1):
        for j in range(na):
            p, q = i * na + j, i * na + (j + 1) % na
            F += [[p, q, q + na], [p, q + na, p + na]]
    return V, np.array(F, np.int64), rng


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tube=tubes())
def test_random_tubes_through_the_pipeline_across_the_seam(tube):
    """Cylindrical maps (u wraps): fields, carving, a wrinkle across the seam, shrinkage."""
    from skinwrinkles.fields.direction_field import interpolate_direction_field
    from skinwrinkles.wrinkles.furrows import carve_fields, normal_map, superimpose
    from skinwrinkles.wrinkles.large_scale import LargeOptions, Wrinkle
    from skinwrinkles.wrinkles.generation import apply_large_wrinkles
    from skinwrinkles.dynamics.shrinkage import shrinkage
    from skinwrinkles.texture.space import MappingOptions, map_mesh
    V, F, rng = tube
    try:
        ts = map_mesh(V, F, MappingOptions(method="cylindrical",
                                           minimize=str(rng.choice(["none", "harmonic"]))))
    except SkinwrinklesError as e:     # a strongly twisted cone can fold: said in one line
        assert "folds" in e.line() and "mapping.axis" in e.line()
        return
    assert ts.wrap_u and np.isfinite(ts.uv).all()
    X = interpolate_direction_field(V, F, rng.choice(len(V), 2, replace=False),
                                    [[0.6, 0.1], [0.2, 0.5]])
    H = carve_fields(ts.uv, F, [X, X[:, ::-1]], 32, seed=1, wrap_u=True)
    assert all(np.isfinite(h).all() and 0 <= h.min() and h.max() <= 1 for h in H)
    assert np.isfinite(normal_map(superimpose(*H), 2.0, wrap_u=True)).all()
    u0, v = rng.uniform(0.8, 0.99), rng.uniform(0.2, 0.8)
    w = Wrinkle(control=[[u0, v], [min(u0 + 0.05, 1.0), v], [0.02, v], [0.1, v]],
                depth=0.5, width=float(0.02 * np.ptp(V, axis=0).max()))
    res = apply_large_wrinkles(V, F, ts.uv, LargeOptions(wrinkles=[w], max_triangles=200_000),
                               wrap_u=True)
    assert np.isfinite(res.wrinkled).all() and np.isfinite(res.UV).all()
    assert np.linalg.norm(res.wrinkled - res.V, axis=1).max() <= w.depth * (1 + 1e-6)
    s = shrinkage(ts.uv, F, V, V * [0.8, 0.8, 1.1], X, wrap_u=True)
    assert np.isfinite(s).all() and (s <= 1 + 1e-9).all()


def test_short_wide_tube_gets_its_axis():
    """A tube wider than long: the fitted cylinder axis runs along it, and the map is one-to-one
    (the vertices' longest direction lies across such a tube, and its map folded)."""
    from skinwrinkles.texture.space import MappingOptions, map_mesh
    na, nl, r, length = 8, 5, 40.0, 10.0
    t = np.repeat(np.linspace(0, 1, nl), na)
    a = np.tile(2 * np.pi * np.arange(na) / na, nl)
    V = np.c_[r * np.cos(a), r * np.sin(a), length * t]
    F = np.array([[i * na + j, i * na + (j + 1) % na, i * na + (j + 1) % na + na]
                  for i in range(nl - 1) for j in range(na)]
                 + [[i * na + j, i * na + (j + 1) % na + na, i * na + j + na]
                    for i in range(nl - 1) for j in range(na)])
    ts = map_mesh(V, F, MappingOptions(method="cylindrical", minimize="none"))
    assert abs(abs(ts.report["projection"]["axis"][2]) - 1.0) < 1e-9
    assert ts.report["one_to_one"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sheet=sheets(), frac=st.floats(0.0, 0.5), holes=st.sampled_from(["fill", "fixed"]),
       minimize=st.sampled_from(["none", "harmonic", "lscm"]),
       weights=st.sampled_from(["cotangent", "mean_value"]), convexify=st.sampled_from([0.0, 1.0]))
def test_sheets_with_holes_and_pieces_map_or_say_why(sheet, frac, holes, minimize, weights,
                                                     convexify):
    """Random triangles removed (holes, separate pieces, bowties, unused vertices): every
    mapping option gives a finite one-to-one map or a MappingError (LSCM raised RuntimeError)."""
    from skinwrinkles.core.errors import MappingError
    from skinwrinkles.texture.space import MappingOptions, map_mesh
    V, F, rng = sheet
    F = F[rng.random(len(F)) >= frac]
    if len(F) == 0:
        return
    opt = MappingOptions(method="planar", axis=[0.0, 0.0, 1.0], minimize=minimize, holes=holes,
                         weights=weights, convexify=convexify)
    try:
        ts = map_mesh(V, F, opt)
    except MappingError as e:
        assert e.line()
        return
    used = np.unique(F)
    assert np.isfinite(ts.uv[used]).all() and ts.report["one_to_one"]
