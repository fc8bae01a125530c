"""One unit table and one OBJ writer, shared by mesh files and exports."""

import dataclasses

import numpy as np
import pytest

from conftest import grid
from skinwrinkles.commands import compare
from skinwrinkles.core.errors import UsageError
from skinwrinkles.core.units import EXPORT_UNITS, UNIT_TO_MM, UNITS, mm_per
from skinwrinkles.export.exporter import UNIT_SCALE, write_obj
from skinwrinkles.io.meshes import load_mesh, save_mesh
from skinwrinkles.mesh import mesh
from skinwrinkles.scene import PartSpec


def test_every_unit_list_is_the_one_table():
    assert UNITS == tuple(UNIT_TO_MM)
    assert mesh.UNIT_TO_MM is UNIT_TO_MM
    assert compare.UNITS is UNITS
    unit = next(f for f in dataclasses.fields(PartSpec) if f.name == "unit")
    assert unit.metadata["choices"] is UNITS
    assert set(UNIT_SCALE) == set(EXPORT_UNITS) <= set(UNITS)
    for u in EXPORT_UNITS:
        assert UNIT_SCALE[u] * UNIT_TO_MM[u] == pytest.approx(1.0, abs=1e-15)
    assert mm_per("in") == 25.4
    with pytest.raises(UsageError):
        mm_per("furlong")


def test_export_and_save_mesh_write_the_same_obj_lines(tmp_path):
    V, F = grid(4, 30.0)
    V[:, 2] = 0.1 * V[:, 0] ** 1.5 + 1 / 3
    UV = V[:, :2] / 30.0
    N = np.tile([0.0, 0.6, 0.8], (len(V), 1))
    a = write_obj(tmp_path / "a.obj", V, F, UV, N, unit="m").read_text().splitlines()
    b = save_mesh(tmp_path / "b.obj", V, F, UV=UV, N=N, unit="m").read_text().splitlines()
    body = lambda lines: [s for s in lines if s.split()[0] in ("v", "vt", "vn", "f")]  # noqa
    assert body(a) == body(b)
    assert "mtllib wrinkled.mtl" in a and "usemtl skin" in a and "o skin" in a
    assert len(body(a)) == 3 * len(V) + len(F)
    # 8 significant digits, in metres: the mesh comes back to 1e-8 relative
    m = load_mesh(tmp_path / "b.obj", unit="m")
    np.testing.assert_allclose(m.V, V, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(m.UV, UV, rtol=1e-7, atol=1e-9)
