import os

import numpy as np
import pytest
from hypothesis import settings
from pygltflib import GLTF2

# numba's cache would otherwise go next to the sources (fine) or fail on read-only installs
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", ".numba_cache"))

# Hypothesis: random exploration locally (a new seed each run finds new cases), but in CI
# (the CI variable is set) the same examples every run, so a rare seed cannot turn CI red
# by chance; HYPOTHESIS_PROFILE=ci reproduces CI's examples on any machine.
settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
settings.register_profile("dev", print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev"))


def grid(n: int = 10, size: float = 10.0):
    """A triangulated n x n planar grid in z = 0, side ``size`` mm: V (k,3), F (m,3)."""
    xs = np.linspace(0.0, size, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="xy")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    idx = np.arange((n + 1) * (n + 1)).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int64)
    return V, F


def uv_grid(n, lo=0.0, hi=1.0):
    """A triangulated square [lo, hi]^2 with n x n cells: uv and faces."""
    t = np.linspace(lo, hi, n + 1)
    u, v = np.meshgrid(t, t)
    uv = np.stack([u.ravel(), v.ravel()], 1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return uv, F


def uv_cylinder(nu, nv):
    """A cylinder's uv: nu columns around (u wraps; no duplicated seam vertices)."""
    u, v = np.meshgrid(np.arange(nu) / nu, np.linspace(0, 1, nv + 1))
    uv = np.stack([u.ravel(), v.ravel()], 1)
    idx = np.arange((nv + 1) * nu).reshape(nv + 1, nu)
    a = idx[:-1, :].ravel()
    b = np.roll(idx[:-1, :], -1, axis=1).ravel()
    c = np.roll(idx[1:, :], -1, axis=1).ravel()
    d = idx[1:, :].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return uv, F


def load_or_clear_error(path):
    """Load ``path`` as a mesh: either a valid mesh comes back, or a MeshError naming
    the file is raised (never another exception). Returns the Mesh, or None."""
    from skinwrinkles.core.errors import MeshError
    from skinwrinkles.io.meshes import load_mesh
    try:
        m = load_mesh(path)
    except MeshError as e:
        assert str(path.name) in e.line()
        return None
    assert np.isfinite(m.V).all() and len(m.F) > 0
    assert m.F.min() >= 0 and m.F.max() < len(m.V)
    return m


@pytest.fixture
def plane():
    return grid()


@pytest.fixture(scope="session")
def demo_quick(tmp_path_factory):
    """The folder of one ``skinwrinkles demo --quick`` run, shared by every test that looks
    at the demo (test_demo, test_gallery). It runs in this process, through the command
    line's ``main``, so that coverage sees the demo command and every gallery topic."""
    import contextlib
    import io

    from skinwrinkles.cli import main
    out = tmp_path_factory.mktemp("demo") / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["demo", "--quick", "--out", str(out)])
    assert code == 0, err.getvalue()[-3000:]
    return out


# glTF 2.0, section 3.6.2: accessor componentType and type
_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
              5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def glb_accessor(g, blob, index):
    """The data of accessor ``index`` of the GLB ``g`` as a (count, width) array, decoded by
    hand from its BIN chunk ``blob`` (little-endian, byteStride honoured)."""
    acc = g.accessors[index]
    view = g.bufferViews[acc.bufferView]
    assert view.buffer == 0 and g.buffers[0].uri is None        # the GLB's own BIN chunk
    dtype = np.dtype(_COMPONENT[acc.componentType]).newbyteorder("<")
    width = _WIDTH[acc.type]
    item = dtype.itemsize * width
    stride = view.byteStride or item
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    assert start + stride * (acc.count - 1) + item <= (view.byteOffset or 0) + view.byteLength
    rows = np.frombuffer(blob, np.uint8, count=stride * (acc.count - 1) + item, offset=start)
    rows = np.lib.stride_tricks.as_strided(rows, (acc.count, item), (stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(acc.count, width)


def read_glb(path):
    """Read a .glb with pygltflib (not trimesh, which writes ours and would undo its own
    v flip): (GLTF2, BIN chunk, {"V", "N", "UV", "F"}) of its one mesh's one triangle
    primitive, N and UV None when absent. Checks glTF's required POSITION min and max."""
    g = GLTF2().load_binary(str(path))
    assert g.asset.version == "2.0"
    blob = g.binary_blob()
    assert len(g.meshes) == 1 and len(g.meshes[0].primitives) == 1
    scene = g.scenes[g.scene or 0]
    assert [g.nodes[n].mesh for n in scene.nodes] == [0]
    prim = g.meshes[0].primitives[0]
    assert prim.mode in (None, 4)                                 # TRIANGLES
    a = prim.attributes
    get = lambda i: None if i is None else glb_accessor(g, blob, i)   # noqa: E731
    out = {"V": get(a.POSITION), "N": get(a.NORMAL), "UV": get(a.TEXCOORD_0),
           "F": get(prim.indices).reshape(-1, 3).astype(np.int64)}
    pos = g.accessors[a.POSITION]
    assert pos.componentType == 5126
    np.testing.assert_allclose(pos.min, out["V"].min(0), rtol=1e-6)
    np.testing.assert_allclose(pos.max, out["V"].max(0), rtol=1e-6)
    assert out["F"].min() >= 0 and out["F"].max() < len(out["V"])
    return g, blob, out
