"""compare: the paper's vertex-to-nearest-triangle distance, both ways."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skinwrinkles.experiments.compare import compare, distance_stats, heat_map, vertex_to_surface


def grid(n=8, size=10.0, z=0.0):
    """A flat n x n vertex grid of side ``size`` mm at height z, triangulated."""
    xs = np.linspace(0, size, n)
    X, Y = np.meshgrid(xs, xs)
    V = np.stack([X.ravel(), Y.ravel(), np.full(n * n, z)], axis=1)
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    F = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    return V, F.astype(np.int64)


def bumpy(n=12, amp=1.5):
    V, F = grid(n)
    V[:, 2] = amp * np.sin(V[:, 0]) * np.cos(0.7 * V[:, 1])
    return V, F


def test_mesh_against_itself_is_zero():
    V, F = bumpy()
    r = compare(V, F, V, F)
    for key in ("a_to_b", "b_to_a", "both"):
        assert r.stats[key]["max"] < 1e-9
    assert r.d_ab.shape == (len(V),)


@pytest.mark.parametrize("offset", [0.25, 1.0, 3.7])
def test_parallel_planes_give_the_exact_offset(offset):
    V, F = grid(6)
    W, G = grid(9, z=offset)  # a different triangulation of the same square
    r = compare(V, F, W, G)
    for key in ("a_to_b", "b_to_a", "both"):
        s = r.stats[key]
        assert s["mean"] == pytest.approx(offset, abs=1e-9)
        assert s["rms"] == pytest.approx(offset, abs=1e-9)
        assert s["p95"] == pytest.approx(offset, abs=1e-9)
        assert s["max"] == pytest.approx(offset, abs=1e-9)


def test_pooled_statistics_are_symmetric_directed_ones_swap():
    A, FA = bumpy(10)
    B, FB = grid(7, size=6.0, z=0.3)  # a smaller plane inside A's footprint
    r1, r2 = compare(A, FA, B, FB), compare(B, FB, A, FA)
    assert r1.stats["both"] == pytest.approx(r2.stats["both"])
    assert r1.stats["a_to_b"] == pytest.approx(r2.stats["b_to_a"])
    np.testing.assert_allclose(r1.d_ab, r2.d_ba)
    # the directed distances differ here: A reaches beyond B, B does not beyond A
    assert r1.stats["a_to_b"]["max"] > r1.stats["b_to_a"]["max"] + 1.0


def test_distance_is_to_triangles_not_vertices():
    # a point above the middle of a big triangle is at its height, far from any vertex
    V = np.array([[0.0, 0, 0], [100, 0, 0], [0, 100, 0]])
    F = np.array([[0, 1, 2]])
    d = vertex_to_surface(np.array([[20.0, 20.0, 2.0]]), V, F)
    assert d[0] == pytest.approx(2.0)


@settings(max_examples=20, deadline=None)
@given(t=st.tuples(*[st.floats(-50, 50)] * 3), angle=st.floats(0, 2 * np.pi))
def test_rigid_motion_of_both_keeps_the_distances(t, angle):
    A, FA = bumpy(8)
    B, FB = grid(8, z=0.5)
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    r0 = compare(A, FA, B, FB)
    r1 = compare(A @ R.T + t, FA, B @ R.T + t, FB)
    np.testing.assert_allclose(r1.d_ab, r0.d_ab, atol=1e-7)
    np.testing.assert_allclose(r1.d_ba, r0.d_ba, atol=1e-7)


def test_stats_of_known_values():
    s = distance_stats(np.array([0.0, 3.0, 4.0]))
    assert s["mean"] == pytest.approx(7 / 3)
    assert s["rms"] == pytest.approx(np.sqrt(25 / 3))
    assert s["max"] == 4.0 and s["count"] == 3


def test_heat_map_writes_a_picture(tmp_path):
    V, F = bumpy(10)
    p = heat_map(tmp_path / "h.png", V, F, np.abs(V[:, 2]), title="t")
    from PIL import Image
    im = Image.open(p)
    assert im.size[0] > 100 and im.size[1] > 100


def test_command_json_and_out(tmp_path, capsys):
    from skinwrinkles.cli import main
    from skinwrinkles.io.meshes import save_mesh
    V, F = grid(5)
    save_mesh(tmp_path / "a.obj", V, F)
    save_mesh(tmp_path / "b.obj", V + [0, 0, 0.2], F, unit="cm")  # 0.02 cm = 0.2 mm
    rc = main(["compare", str(tmp_path / "a.obj"), str(tmp_path / "b.obj"), "--unit-b", "cm",
               "--json", "--out", str(tmp_path / "o")])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["both"]["mean"] == pytest.approx(0.2, abs=1e-6)
    assert (tmp_path / "o" / "heat_a.png").is_file() and (tmp_path / "o" / "compare.json").is_file()


def test_command_missing_file_is_a_user_error(tmp_path):
    from skinwrinkles.cli import main
    assert main(["compare", str(tmp_path / "no.obj"), str(tmp_path / "no2.obj")]) == 3
