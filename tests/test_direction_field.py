"""Direction fields (Section 5.1): harmonic interpolation of the user's vectors."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import grid
from skinwrinkles.fields.direction_field import (DirectionVector, FieldSpec, dirichlet_energy,
                                          fields_from_specs, interpolate_direction_field,
                                          resolve_vectors)
from skinwrinkles.core.errors import SceneError
from skinwrinkles.core.params import from_mapping


def bumpy(n=12):
    V, F = grid(n, 20.0)
    V[:, 2] = 2.0 * np.sin(V[:, 0] / 3.0) * np.cos(V[:, 1] / 4.0)
    return V, F


IDS = np.array([0, 12, 84, 168, 100])
VECS = np.array([[0.5, 0.0], [0.0, 0.7], [0.3, 0.3], [-0.2, 0.6], [0.9, 0.1]])


def test_constraints_are_reproduced_exactly():
    V, F = bumpy()
    X = interpolate_direction_field(V, F, IDS, VECS)
    assert X.shape == (len(V), 2)
    assert np.array_equal(X[IDS], VECS)
    assert np.linalg.norm(X, axis=1).max() <= 1.0 + 1e-12


def test_equal_constraints_give_a_constant_field():
    V, F = bumpy()
    X = interpolate_direction_field(V, F, [3, 50, 160], [[0.3, 0.4]] * 3)
    assert np.allclose(X, [0.3, 0.4])


def test_interior_satisfies_the_harmonic_equation():
    from skinwrinkles.texture.space import cotangent_matrix
    V, F = bumpy()
    X = interpolate_direction_field(V, F, IDS, VECS)
    R = cotangent_matrix(V, F) @ X
    free = np.setdiff1d(np.arange(len(V)), IDS)
    assert np.abs(R[free]).max() < 1e-10
    assert np.abs(R[IDS]).max() > 1e-3       # the constraints are where the "sources" are


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(1e-3, 1.0))
def test_energy_is_minimal_among_perturbations_keeping_constraints(seed, scale):
    V, F = bumpy(8)
    rng = np.random.default_rng(seed)
    ids = rng.choice(len(V), size=4, replace=False)
    ang = rng.uniform(0, 2 * np.pi, 4)
    vec = rng.uniform(0.1, 1.0, (4, 1)) * np.stack([np.cos(ang), np.sin(ang)], 1)
    X = interpolate_direction_field(V, F, ids, vec)
    # the clip to length 1 can only bite far from the data; these fields stay inside
    delta = rng.normal(0, scale, X.shape)
    delta[ids] = 0.0
    assert dirichlet_energy(V, F, X) <= dirichlet_energy(V, F, X + delta) + 1e-12


@pytest.mark.parametrize("ids, vecs, match", [
    ([], np.zeros((0, 2)), "no direction vectors"),
    ([1000], [[0.5, 0.0]], "out of range"),
    ([-1], [[0.5, 0.0]], "out of range"),
    ([3], [[1.5, 0.0]], "magnitude 1.5"),
    ([3, 4], [[0.0, 0.0], [0.0, 0.0]], "every direction vector is zero"),
    ([3, 3], [[0.5, 0.0], [0.0, 0.5]], "two different vectors"),
    ([3], [[np.nan, 0.0]], "not finite"),
])
def test_bad_constraints_give_a_clear_error(ids, vecs, match):
    V, F = bumpy(6)
    with pytest.raises(ValueError, match=match) as e:
        interpolate_direction_field(V, F, ids, vecs)
    assert isinstance(e.value, SceneError)
    assert "\n" not in str(e.value) and "fix:" in str(e.value)


def test_every_connected_part_needs_a_vector():
    V, F = grid(4, 5.0)
    V2 = np.concatenate([V, V + [20.0, 0, 0]])
    F2 = np.concatenate([F, F + len(V)])
    with pytest.raises(SceneError, match="connected part"):
        interpolate_direction_field(V2, F2, [0], [[0.5, 0.0]])
    X = interpolate_direction_field(V2, F2, [0, len(V)], [[0.5, 0.0], [0.0, 0.5]])
    assert np.allclose(X[:len(V)], [0.5, 0.0]) and np.allclose(X[len(V):], [0.0, 0.5])


def test_vectors_from_a_scene_table():
    spec = from_mapping(FieldSpec, {
        "name": "family 1",
        "vectors": [{"vertex": 5, "angle": 90.0, "magnitude": 0.4},
                    {"near_point": [10.0, 10.0, 0.0], "direction": [3.0, 4.0], "magnitude": 1.0},
                    {"near_uv": [1.0, 0.0], "angle": 0.0}]}, where="field[0]")
    V, F = grid(10, 10.0)
    uv = V[:, :2] / 10.0
    ids, vecs = resolve_vectors(spec, V, uv, F)
    assert ids[0] == 5 and np.allclose(vecs[0], [0.0, 0.4], atol=1e-12)
    assert np.allclose(V[ids[1]], [10.0, 10.0, 0.0]) and np.allclose(vecs[1], [0.6, 0.8])
    assert np.allclose(uv[ids[2]], [1.0, 0.0]) and np.allclose(vecs[2], [0.5, 0.0])
    fields = fields_from_specs([spec, spec], V, F, uv)
    assert len(fields) == 2 and np.array_equal(fields[0][ids], vecs)


@pytest.mark.parametrize("entry, match", [
    ({"angle": 10.0}, "exactly one of vertex"),
    ({"vertex": 1, "near_uv": [0.1, 0.2], "angle": 10.0}, "exactly one of vertex"),
    ({"vertex": 1}, "exactly one of direction and angle"),
    ({"vertex": 1, "angle": 10.0, "direction": [1.0, 0.0]}, "exactly one of direction"),
    ({"vertex": 1, "direction": [0.0, 0.0]}, "zero vector"),
    ({"vertex": 1, "angle": 0.0, "magnitude": 1.5}, "out of range"),
    ({"near_uv": [0.5, 2.0], "angle": 0.0}, "out of range"),
])
def test_bad_scene_entries_name_the_key(entry, match):
    with pytest.raises(SceneError, match=match) as e:
        from_mapping(FieldSpec, {"name": "a", "vectors": [entry]}, where="field[0]", file="s.toml")
    assert "s.toml" in str(e.value) and "field[0]" in str(e.value)


def test_vertex_out_of_range_in_a_scene():
    spec = FieldSpec(name="a", vectors=[DirectionVector(vertex=10_000, angle=0.0)])
    V, F = grid(4, 5.0)
    with pytest.raises(SceneError, match="vertex 10000 is out of range") as e:
        fields_from_specs([spec], V, F, V[:, :2], source="s.toml")
    assert "field[0]" in str(e.value) and "vectors[0].vertex" in str(e.value)


def test_a_field_without_vectors_is_refused():
    with pytest.raises(SceneError, match="no \\[\\[field.vectors\\]\\]"):
        from_mapping(FieldSpec, {"name": "empty"}, where="field[0]", file="s.toml")


def test_bundled_hand_fields_look_like_figure_4():
    import skinwrinkles.session.stages as pipeline
    from skinwrinkles.scene import load_scene
    scene = load_scene("hand")
    body = pipeline.load_body(scene)
    ts = pipeline.texture_space_of(scene, body)
    fields = pipeline.direction_fields_of(scene, body, ts)
    assert len(fields) == 2
    given = [resolve_vectors(s, body.V, ts.uv, body.F) for s in scene.field]
    mags = np.concatenate([np.linalg.norm(g[1], axis=1) for g in given])
    assert 0.4 <= mags.mean() <= 0.65                  # the paper's average is about 0.5
    used = np.unique(body.F)
    for X in fields:
        m = np.linalg.norm(X[used], axis=1)
        assert m.max() <= 1.0 + 1e-12 and m.min() > 0.05
    # the two families cross: on the back of the hand (the first four entries of the
    # scene) they are 40..80 degrees apart
    ids = given[0][0]
    a = np.arctan2(fields[0][ids, 1], fields[0][ids, 0])
    b = np.arctan2(fields[1][ids, 1], fields[1][ids, 0])
    sep = np.degrees(np.abs(np.angle(np.exp(1j * (a - b)))))
    assert (sep[:4] >= 40).all() and (sep[:4] <= 80).all()
    # and the magnitude is larger at the knuckles (entries 8..11) than on the back
    m0 = np.linalg.norm(fields[0][ids], axis=1)
    assert m0[8:12].mean() > m0[:4].mean()


def test_near_uv_wraps_round_the_seam():
    V, F = grid(4, 5.0)
    uv = np.stack([np.linspace(0.0, 0.99, len(V)), np.full(len(V), 0.5)], axis=1)
    spec = FieldSpec(name="a", vectors=[DirectionVector(near_uv=[0.001, 0.5], angle=0.0)])
    assert resolve_vectors(spec, V, uv, F)[0][0] == 0
    spec = FieldSpec(name="a", vectors=[DirectionVector(near_uv=[0.9999, 0.5], angle=0.0)])
    assert resolve_vectors(spec, V, uv, F)[0][0] == len(V) - 1
    assert resolve_vectors(spec, V, uv, F, wrap_u=True)[0][0] == 0   # 1e-4 away round the seam
