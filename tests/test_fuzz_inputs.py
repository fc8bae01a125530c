"""Fuzzing the mesh loader and the scene parser: bad input is an error, never a crash."""


from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import load_or_clear_error
from skinwrinkles.core.errors import MeshError, SceneError, SkinwrinklesError
from skinwrinkles.io.meshes import load_mesh

_token = st.one_of(
    st.integers(-5, 8).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["nan", "inf", "-inf", "1e309", "x", "1/2/3", "2//1", "0", ""]),
)
_line = st.tuples(st.sampled_from(["v", "vt", "vn", "f", "g", "#", "o", "usemtl"]),
                  st.lists(_token, min_size=0, max_size=5)).map(lambda t: " ".join([t[0], *t[1]]))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=st.lists(_line, min_size=0, max_size=12))
def test_random_obj_loads_or_raises_mesh_error(tmp_path, lines):
    p = tmp_path / "fuzz.obj"
    p.write_text("\n".join(lines) + "\n")
    load_or_clear_error(p)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(min_size=1, max_size=300))
def test_random_bytes_as_obj_or_ply(tmp_path, data):
    for ext in (".obj", ".ply", ".glb"):
        p = tmp_path / f"fuzz{ext}"
        p.write_bytes(data)
        try:
            load_mesh(p)
        except MeshError:
            pass


_value = st.recursive(
    st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=False, width=32), st.booleans(),
              st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)
_sections = ["scene", "part", "mapping", "field", "fine", "multipart", "large", "animation",
             "skin", "render", "bogus"]


@settings(max_examples=80, deadline=None)
@given(table=st.dictionaries(st.sampled_from(_sections),
                             st.one_of(st.dictionaries(st.text(min_size=1, max_size=12), _value,
                                                       max_size=4),
                                       st.lists(st.dictionaries(st.text(min_size=1, max_size=8),
                                                                _value, max_size=3), max_size=2),
                                       _value),
                             max_size=4))
def test_random_scene_tables_validate_or_raise_scene_error(table):
    from skinwrinkles.scene import scene_from_dict
    try:
        scene_from_dict(table, file="fuzz.toml")
    except SceneError as e:
        assert e.line().startswith("fuzz.toml")
    except SkinwrinklesError:
        pass
