"""The texture space travels as one object: every function taking ``UV, ..., wrap_u``
takes a TextureSpace in the UV position instead, with identical results.

The mesh is a tube mapped cylindrically (u wraps), so ``wrap_u`` matters: each
function is called once with (UV array, wrap_u=True) and once with the
TextureSpace alone, and the two results must be equal to the bit. An explicit
``wrap_u`` that contradicts the TextureSpace's raises a ValueError naming both.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from skinwrinkles.dynamics.frame import FrameUpdater, HeightModulator
from skinwrinkles.dynamics.shrinkage import (ShrinkageOperator, shrinkage, shrinkage_map,
                                             texture_direction)
from skinwrinkles.export.exporter import unweld_seam
from skinwrinkles.fields.direction_field import (DirectionVector, FieldSpec, fields_from_specs,
                                                 resolve_vectors)
from skinwrinkles.texture import space
from skinwrinkles.texture.raster import rasterize, rasterize_attribute, triangle_index_image
from skinwrinkles.texture.uv import TextureSpace, as_texture_space, uv_and_wrap
from skinwrinkles.wrinkles.furrows import (carve, carve_all, carve_fields, carve_furrows,
                                           texel_size_mm)
from skinwrinkles.wrinkles.generation import apply_large_wrinkles
from skinwrinkles.wrinkles.large_scale import (LargeOptions, Wrinkle, WrinkleSet, vertex_metric,
                                               wrinkle_field, wrinkle_field_numpy)
from skinwrinkles.wrinkles.placement import plane_cut_wrinkle
from skinwrinkles.wrinkles.refinement import refine_mesh, triangles_near_wrinkles


def tube(k: int = 24, rows: int = 8, radius: float = 10.0, length: float = 30.0):
    """A open tube around z, mapped cylindrically: u = angle / 2 pi (wraps), v along z."""
    j, i = np.meshgrid(np.arange(k), np.arange(rows))
    a = 2 * np.pi * j.ravel() / k
    z = length * i.ravel() / (rows - 1)
    V = np.c_[radius * np.cos(a), radius * np.sin(a), z]
    UV = np.c_[j.ravel() / k, 0.1 + 0.8 * i.ravel() / (rows - 1)]
    idx = lambda r, c: r * k + c % k  # noqa: E731
    F = []
    for r in range(rows - 1):
        for c in range(k):
            F += [[idx(r, c), idx(r, c + 1), idx(r + 1, c + 1)],
                  [idx(r, c), idx(r + 1, c + 1), idx(r + 1, c)]]
    return V.astype(np.float64), np.asarray(F, dtype=np.int64), UV.astype(np.float64)


V, F, UV = tube()
N = len(V)
FIELD = np.tile([0.6, 0.2], (N, 1))
#: a wrinkle around the tube, across the seam u = 0 = 1
WRINKLE = Wrinkle(name="ring", control=[[0.85, 0.5], [0.95, 0.5], [0.05, 0.5], [0.15, 0.5]],
                  depth=0.5, width=1.5)
OPTIONS = LargeOptions(wrinkles=[WRINKLE], band=3.0, refine_fraction=2.0)
SPEC = FieldSpec(name="f", vectors=[DirectionVector(near_uv=[0.99, 0.5], direction=[1.0, 0.0]),
                                    DirectionVector(near_uv=[0.5, 0.2], direction=[0.0, 1.0])])
DEFORMED = V * np.array([1.0, 1.0, 0.8])


def equal(a, b, where="result"):
    """Bit-equal results: arrays, sparse matrices, sequences, dicts, dataclasses, scalars."""
    if isinstance(a, TextureSpace):
        a, b = (a.uv, a.wrap_u), (b.uv, b.wrap_u)
    if sp.issparse(a):
        assert sp.issparse(b) and a.shape == b.shape and (a != b).nnz == 0, where
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=where)
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        for f in dataclasses.fields(a):
            if f.name not in ("seconds", "timings"):
                equal(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            if k not in ("seconds", "timings", "timings_s"):
                equal(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            equal(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), where
    else:
        assert a == b, where


def _ws(uv, **kw):
    ws = WrinkleSet(V, F, uv, [WRINKLE], OPTIONS, **kw)
    return ws.ids, ws.profile, ws.tangent, ws.displacement()


def _updater(uv, **kw):
    up = FrameUpdater(V, F, uv, fields=[FIELD, FIELD[:, ::-1]], **kw)
    st = up.update(DEFORMED)
    return st.V, st.N, st.s_fine


def _modulator(uv, **kw):
    h = np.linspace(0.0, 1.0, 32 * 32).reshape(32, 32)
    hm = HeightModulator(uv, F, [h, h.T], **kw)
    return hm(np.tile(np.linspace(-0.5, 0.5, N), (2, 1)))


def _refine(uv, **kw):
    V2, F2, UV2, att, P = refine_mesh(V, F, uv, [WRINKLE], OPTIONS, attributes={"x": V[:, 0]},
                                      return_interpolation=True, **kw)
    return V2, F2, UV2, att, P


def _large(uv, **kw):
    r = apply_large_wrinkles(V, F, uv, OPTIONS, **kw)
    return r.V, r.F, r.UV, r.normals, r.wrinkled


#: name -> call(uv, **wrap_kw): every public function taking UV (and wrap_u)
CALLS = {
    "rasterize": lambda uv, **kw: rasterize(uv, F, 48, **kw),
    "triangle_index_image": lambda uv, **kw: triangle_index_image(uv, F, 48, **kw),
    "rasterize_attribute": lambda uv, **kw: rasterize_attribute(uv, F, V[:, 2], 48, **kw),
    "jacobian_scale": lambda uv, **kw: space.jacobian_scale(V, F, uv, **kw),
    "fit_unit_square": lambda uv, **kw: space.fit_unit_square(uv, F, 0.05, "uniform", **kw),
    "split_loops": lambda uv, **kw: space.split_loops(V, F, uv, **kw),
    "harmonic_map": lambda uv, **kw: space.harmonic_map(V, F, uv, **kw),
    "resolve_vectors": lambda uv, **kw: resolve_vectors(SPEC, V, uv, F, **kw),
    "fields_from_specs": lambda uv, **kw: fields_from_specs([SPEC], V, F, uv, **kw),
    "carve_furrows": lambda uv, **kw: carve_furrows(uv, F, FIELD, 48, 3, **kw),
    "carve": lambda uv, **kw: carve(uv, F, FIELD, 48, seed=3, **kw),
    "carve_all": lambda uv, **kw: carve_all(uv, F, [FIELD, FIELD[:, ::-1]], 48, 3, workers=1,
                                            **kw),
    "carve_fields": lambda uv, **kw: carve_fields(uv, F, [FIELD], 48, 3, **kw),
    "texel_size_mm": lambda uv, **kw: texel_size_mm(V, F, uv, 48, **kw),
    "vertex_metric": lambda uv, **kw: vertex_metric(V, F, uv, **kw),
    "wrinkle_field": lambda uv, **kw: wrinkle_field(
        uv, vertex_metric(V, F, UV, True), WRINKLE, 3.0, **kw),
    "wrinkle_field_numpy": lambda uv, **kw: wrinkle_field_numpy(
        uv, vertex_metric(V, F, UV, True), WRINKLE, 3.0, **kw),
    "WrinkleSet": _ws,
    "triangles_near_wrinkles": lambda uv, **kw: triangles_near_wrinkles(
        V, F, uv, [WRINKLE], OPTIONS, **kw),
    "refine_mesh": _refine,
    "apply_large_wrinkles": _large,
    "plane_cut_wrinkle": lambda uv, **kw: dataclasses.asdict(plane_cut_wrinkle(
        V, F, uv, [0.0, 0.0, 15.0], [0.0, 0.0, 1.0], trim=0.0, **kw)),
    "shrinkage": lambda uv, **kw: shrinkage(uv, F, V, DEFORMED, FIELD, **kw),
    "ShrinkageOperator": lambda uv, **kw: ShrinkageOperator(uv, F, FIELD, **kw)(DEFORMED, V),
    "texture_direction": lambda uv, **kw: texture_direction(V, F, uv, [1.0, 0.0, 0.0], **kw),
    "shrinkage_map": lambda uv, **kw: shrinkage_map(uv, F, np.linspace(-1, 1, N), 48, **kw),
    "FrameUpdater": _updater,
    "HeightModulator": _modulator,
    "unweld_seam": lambda uv, **kw: unweld_seam(V, F, uv, extra=[V], **kw),
}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_the_texture_space_gives_what_the_array_and_flag_give(name):
    call = CALLS[name]
    ts = TextureSpace(UV.copy(), wrap_u=True)
    expected = call(UV.copy(), wrap_u=True)
    equal(call(ts), expected, name)
    equal(call(ts, wrap_u=True), expected, name)        # an agreeing flag is fine
    # an array without a flag is not wrapped: the TextureSpace's False agrees with it
    equal(call(TextureSpace(UV.copy())), call(UV.copy()), name)


@pytest.mark.parametrize("name", sorted(CALLS))
def test_a_contradicting_wrap_u_raises(name):
    with pytest.raises(ValueError, match=r"wrap_u=False contradicts the wrap_u=True"):
        CALLS[name](TextureSpace(UV.copy(), wrap_u=True), wrap_u=False)


def test_the_flag_matters_on_this_mesh():
    """The tube's seam makes wrap_u change results (so the tests above can tell)."""
    a = rasterize(UV, F, 48, wrap_u=True)[0]
    b = rasterize(UV, F, 48, wrap_u=False)[0]
    assert (a >= 0).sum() > (b >= 0).sum()


def test_with_UV_keeps_wrap_u():
    ts = TextureSpace(UV, wrap_u=True, stages=[("a", UV)], report={"flipped": 0})
    UV2 = np.vstack([UV, [[0.5, 0.5]]])
    t2 = ts.with_UV(UV2)
    assert t2.wrap_u is True and t2.UV is UV2 and t2.uv is UV2
    assert t2.stages == [] and t2.report == {}
    assert TextureSpace(UV).with_UV(UV2).wrap_u is False


def test_UV_is_the_uv_alias():
    ts = TextureSpace(UV)
    assert ts.UV is ts.uv
    UV2 = UV * 0.5
    ts.UV = UV2
    assert ts.uv is UV2


def test_as_texture_space_and_uv_and_wrap():
    ts = as_texture_space(UV, wrap_u=True)
    assert isinstance(ts, TextureSpace) and ts.uv is UV and ts.wrap_u is True
    assert as_texture_space(ts) is ts and as_texture_space(ts, True) is ts
    assert as_texture_space(UV).wrap_u is False
    u, w = uv_and_wrap(ts)
    assert u is UV and w is True
    assert uv_and_wrap(UV, None) == (UV, False)
    with pytest.raises(ValueError, match="wrap_u=False contradicts the wrap_u=True of the "
                                         "TextureSpace given as UV"):
        as_texture_space(ts, wrap_u=False)


def test_a_map_made_by_texture_map_carries_its_wrap():
    ts = space.texture_map(V, F, "cylindrical", return_space=True)
    assert isinstance(ts, TextureSpace) and ts.wrap_u
    equal(rasterize(ts, F, 32), rasterize(ts.UV, F, 32, wrap_u=True))
