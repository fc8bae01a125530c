"""Bounded time and memory (issue 16, 6): what the "Bounds" catalogue family does not cover.

The grid boundary-crossing check against the all-pairs one (random inputs), the
30,000-triangle soup's time, real address-space limits (``RLIMIT_AS``) in a child
process, glTF node graphs within the limits, and the frame and disk estimates.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import test_bad_inputs  # noqa: F401  (first: it gathers the cases_*.py modules)
from cases_scale import gltf, instances, soup, sparse
from skinwrinkles.core import resources
from skinwrinkles.core.errors import MeshError, ResourceError
from skinwrinkles.io.meshes import GLTF_LIMITS, load_mesh
from skinwrinkles.mesh.geometry import corner_uv
from skinwrinkles.texture.crossings import boundary_crossing_faces, crossing_edges
from skinwrinkles.texture.space import boundary_edges, mapping_report

EXE = str(Path(sys.executable).with_name("skinwrinkles"))


def brute_crossing_edges(p, q, E, wrap_u):
    """The all-pairs test mapping_report used before (every edge against every other)."""
    n = len(p)
    hit = np.zeros(n, dtype=bool)
    if n < 2:
        return hit

    def orient(a, b, c):
        return ((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
                - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))

    for s in ((-1.0, 0.0, 1.0) if wrap_u else (0.0,)):
        off = np.array([s, 0.0])
        p2, q2 = p + off, q + off
        P1, Q1, P2, Q2 = p[:, None], q[:, None], p2[None], q2[None]
        cross = ((orient(P2, Q2, P1) * orient(P2, Q2, Q1) < 0)
                 & (orient(P1, Q1, P2) * orient(P1, Q1, Q2) < 0))
        share = ((E[:, None, 0] == E[None, :, 0]) | (E[:, None, 0] == E[None, :, 1])
                 | (E[:, None, 1] == E[None, :, 0]) | (E[:, None, 1] == E[None, :, 1]))
        hit |= (cross & ~share).any(axis=1)
    return hit


coords = st.one_of(st.floats(-0.2, 1.2, allow_nan=False),
                   st.sampled_from([0.0, 0.25, 0.5, 1.0]))   # exact ties: touching, collinear


@settings(max_examples=300, deadline=None)
@given(n_v=st.integers(3, 14), data=st.data(), wrap_u=st.booleans())
def test_grid_crossings_equal_the_all_pairs_test(n_v, data, wrap_u):
    """On random small meshes (shared vertices, ties, segments of every length), the grid
    gives exactly the edges the all-pairs test gives, with and without a periodic u."""
    UV = np.array(data.draw(st.lists(st.tuples(coords, coords), min_size=n_v, max_size=n_v)),
                  dtype=np.float64)
    m = data.draw(st.integers(1, 12))
    F = np.array([data.draw(st.permutations(range(n_v)))[:3] for _ in range(m)], np.int64)
    C = corner_uv(UV, F, wrap_u)
    E, face, corner = boundary_edges(F)
    p, q = C[face, corner], C[face, (corner + 1) % 3]
    assert np.array_equal(crossing_edges(p, q, E, wrap_u), brute_crossing_edges(p, q, E, wrap_u))


@pytest.mark.parametrize("wrap_u", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_grid_crossings_on_soups(seed, wrap_u):
    """Soups of 400 triangles of mixed sizes (long edges coarsen the grid) agree too."""
    rng = np.random.default_rng(seed)
    n = 400
    size = rng.choice([0.01, 0.1, 1.5], size=(n, 1, 1))
    T = rng.random((n, 1, 2)) + size * (rng.random((n, 3, 2)) - 0.5)
    UV = T.reshape(-1, 2)
    F = np.arange(3 * n).reshape(n, 3)
    C = corner_uv(UV, F, wrap_u)
    E, face, corner = boundary_edges(F)
    p, q = C[face, corner], C[face, (corner + 1) % 3]
    want = brute_crossing_edges(p, q, E, wrap_u)
    assert want.any()
    assert np.array_equal(crossing_edges(p, q, E, wrap_u), want)
    assert np.array_equal(boundary_crossing_faces(C, face, corner, E, wrap_u),
                          np.unique(face[want]))


def test_the_30000_triangle_soup_is_checked_in_seconds():
    """mapping_report on the 30,000-triangle soup: 227 s with all pairs, now a few seconds."""
    V, F, UV = soup(30_000)
    t = time.perf_counter()
    rep = mapping_report(V, F, UV)
    dt = time.perf_counter() - t
    assert rep["boundary_crossings"] > 10_000 and not rep["one_to_one"]
    assert dt < 20, dt


def test_a_long_chain_of_collinear_edges_stays_fast():
    """100,000 boundary edges in one long strip (every grid cell busy along a line)."""
    n = 50_000
    x = np.linspace(0, 1, n + 1)
    UV = np.r_[np.c_[x, np.zeros(n + 1)], np.c_[x, np.full(n + 1, 1e-3)]]
    a = np.arange(n)
    F = np.r_[np.c_[a, a + 1, a + n + 2], np.c_[a, a + n + 2, a + n + 1]]
    V = np.c_[UV * 100, np.zeros(len(UV))]
    t = time.perf_counter()
    rep = mapping_report(V, F, UV)
    assert rep["boundary_crossings"] == 0 and rep["one_to_one"]
    assert time.perf_counter() - t < 20


# ----------------------------------------------------------------- address space


def _limited(cmd: list[str], limit: int, cwd: Path, timeout: float = 120):
    """Run ``cmd`` under RLIMIT_AS = ``limit`` bytes: (exit code, seconds, stderr)."""
    def pre():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    t = time.perf_counter()
    p = subprocess.run(cmd, preexec_fn=pre, capture_output=True, text=True, cwd=cwd,
                       timeout=timeout)
    return p.returncode, time.perf_counter() - t, p.stderr


SCENE = '[scene]\nname = "t"\n[part]\nmesh = "{}"\n[mapping]\nmethod = "planar"\n'


@pytest.mark.parametrize("name,head,code,says", [
    ("big.obj", b"v 0 0 0\n" * 1200, 3, "binary"),
    ("big.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\n"
                b"property float x\nproperty float y\nproperty float z\nend_header\n", 4,
     "address-space limit"),
    ("big.glb", b"", 3, "not a GLB"),
])
def test_a_12_gib_sparse_file_under_a_memory_limit(tmp_path, name, head, code, says):
    """A 12 GiB sparse file, the command limited to 3 GiB of address space: one clear
    line, in seconds (it used to read the whole file: 12.4 GB resident)."""
    sparse(name, head)(tmp_path)
    (tmp_path / "s.toml").write_text(SCENE.format(name))
    rc, dt, err = _limited([EXE, "map", "s.toml", "--out", "o", "--no-pictures"], 3 * 2**30,
                           tmp_path)
    lines = [l for l in err.splitlines() if l.strip()]
    assert rc == code, err[-2000:]
    assert "Traceback" not in err and says in lines[-1], err[-2000:]
    assert str(tmp_path / name) in lines[-1]
    assert dt < 60, dt
    assert not (tmp_path / "o").exists()


def test_available_memory_takes_the_address_space_limit(tmp_path):
    """In a child under RLIMIT_AS the available memory is at most what the limit leaves."""
    code = ("import json, resource; from skinwrinkles.core import resources as r; "
            "print(json.dumps([r.available_memory(), r.address_space_left()]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS,
                                                             (2 * 2**30, 2 * 2**30)))
    assert p.returncode == 0, p.stderr
    avail, left = eval(p.stdout)
    assert left is not None and 0 < left < 2 * 2**30
    assert avail <= left


def test_a_real_ulimit_refuses_a_large_carve(tmp_path):
    """fine --size 8192 under 2 GiB of address space: refused up front (exit 4), not a
    MemoryError half-way (its 1.6 GiB estimate and the interpreter's 0.5 GiB do not fit;
    under 3 GiB it may now run, since the carving is compact, issue 17)."""
    rc, dt, err = _limited([EXE, "fine", "hand", "--size", "8192", "--out", "o", "--quiet"],
                           2 * 2**30, tmp_path)
    assert rc == 4, err[-2000:]
    assert "address-space limit" in err.splitlines()[-1]


@pytest.mark.slow
def test_a_4096_carve_runs_under_3_gib_of_address_space(tmp_path):
    """fine --size 4096 (about 0.55 GiB at its peak) runs under a 3 GiB address-space
    limit: before issue 17 it needed 2.2 GiB and was refused."""
    rc, dt, err = _limited([EXE, "fine", "hand", "--size", "4096", "--out", "o", "--quiet"],
                           3 * 2**30, tmp_path, timeout=600)
    assert rc == 0, err[-2000:]
    assert (tmp_path / "o" / "normal.png").stat().st_size > 0


# ----------------------------------------------------------------- glTF node graphs


def test_gltf_instances_within_the_limit_load_quickly(tmp_path):
    """A graph within the limits (200 instances of one triangle) loads, all placed."""
    f = tmp_path / "m.gltf"
    f.write_text(instances(200))
    t = time.perf_counter()
    m = load_mesh(f, validate=False)
    assert len(m.F) == 200
    assert time.perf_counter() - t < 20


def test_gltf_limits_are_documented_and_checked(tmp_path):
    assert GLTF_LIMITS["instances"] >= 200 and GLTF_LIMITS["depth"] >= 32
    f = tmp_path / "m.gltf"
    f.write_text(instances(GLTF_LIMITS["instances"] + 1))
    with pytest.raises(MeshError, match="times"):
        load_mesh(f)
    nodes = [{"children": [k + 1]} for k in range(GLTF_LIMITS["depth"] - 1)] + [{"mesh": 0}]
    f.write_text(gltf(nodes))
    assert len(load_mesh(f, validate=False).F) == 1      # exactly as deep as allowed
    deeper = [{"children": [k + 1]} for k in range(GLTF_LIMITS["depth"])] + [{"mesh": 0}]
    f.write_text(gltf(deeper))
    with pytest.raises(MeshError, match="deep"):
        load_mesh(f)


# ----------------------------------------------------------------- frames and disk


def test_frame_bytes_errs_above_what_is_written(tmp_path):
    """frame_bytes is not below the size of a real OBJ frame (v, vt, vn, v/vt/vn faces)."""
    from skinwrinkles.io.meshes import write_obj
    rng = np.random.default_rng(1)
    V = rng.normal(size=(5000, 3)) * 100
    UV = rng.random((5000, 2))
    N = rng.normal(size=(5000, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    F = rng.integers(0, 5000, size=(9000, 3))
    write_obj(tmp_path / "f.obj", V, F, UV, N)
    size = (tmp_path / "f.obj").stat().st_size
    est = resources.frame_bytes(len(V), len(F), "obj")
    assert size <= est <= 1.6 * size, (size, est)


def test_require_frames(tmp_path, monkeypatch):
    resources.require_frames(10, 1000, tmp_path)
    with pytest.raises(ResourceError, match="at most 100,000 frames"):
        resources.require_frames(resources.MAX_FRAMES + 1, 1, tmp_path)
    monkeypatch.setattr(resources, "disk_free", lambda folder: 10_000)
    with pytest.raises(ResourceError, match="is free on"):
        resources.require_frames(11, 1000, tmp_path)
    assert ResourceError.exit_code == 4


def test_disk_free_of_a_folder_not_made_yet(tmp_path):
    assert resources.disk_free(tmp_path / "a" / "b") > 0


# ----------------------------------------------------------------- estimates


# the peaks measured by benchmarks/bench_estimates.py table (docs/estimates.md), MiB: the
# highest of the runs there
MEASURED = [
    ("obj_load_bytes", int(0.88 * 2**20), 7.1), ("obj_load_bytes", int(3.84 * 2**20), 27.4),
    ("obj_load_bytes", int(16.25 * 2**20), 104.5), ("obj_load_bytes", int(69.32 * 2**20), 412),
    ("mapping_bytes", 16_080, 23), ("mapping_bytes", 64_320, 77),
    ("mapping_bytes", 257_280, 352), ("mapping_bytes", 1_029_120, 1691),
    # fine re-measured after the float32 heights (issue 17): 23 bytes a texel
    ("carving_bytes", 1024, 35.2), ("carving_bytes", 2048, 99.3),
    ("carving_bytes", 4096, 372.8), ("carving_bytes", 8192, 1479.6),
    ("carving_bytes", 16384, 5896.4),
    ("export_bytes", 1024, 94.7), ("export_bytes", 2048, 473.2),
    ("export_bytes", 4096, 1958.2), ("export_bytes", 8192, 7895.9),
    ("heights_bytes", 1024, 52.2), ("heights_bytes", 2048, 358),
    ("heights_bytes", 4096, 1252), ("heights_bytes", 8192, 4947),
]


@pytest.mark.parametrize("name,n,peak", MEASURED)
def test_each_estimate_is_within_20_percent_above_its_measured_peak(name, n, peak):
    """Each stage's estimate errs above its measured peak, by at most 20 % (issue 16)."""
    est = getattr(resources, name)(n) / 2**20
    assert peak <= est <= 1.2 * peak, (name, n, est, peak)


def test_estimates_grow_past_the_sizes_measured():
    """Past the largest size measured an estimate keeps growing at least linearly."""
    big = int(69.32 * 2**20)
    assert resources.obj_load_bytes(4 * big) >= 4 * resources.obj_load_bytes(big) * 0.99
    assert resources.mapping_bytes(4_116_480) >= 4 * resources.mapping_bytes(1_029_120)
    for f in (resources.carving_bytes, resources.export_bytes):
        assert f(16384) >= 3.9 * f(8192)
    assert resources.heights_bytes(16384) >= 3.5 * resources.heights_bytes(8192)  # + c S
    # fine's carving is compact (23 bytes a texel): animate and export hold more than it
    assert resources.carving_bytes(8192) <= min(resources.heights_bytes(8192),
                                                resources.export_bytes(8192))
    assert resources.carving_bytes(8192, 2) <= 40 * 8192 * 8192       # issue 17: <= 40 B/texel
