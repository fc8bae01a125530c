"""The catalogue's "Bounds" family: inputs that used to hang or fill memory (issue 16, 6).

Each is refused (or run) in a few seconds with one line: a 30,000-triangle soup,
12 GiB sparse mesh files, hostile glTF node graphs, frame counts past the limit or
past the free disk, memory limited by the address space (``ulimit -v``).
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

from test_bad_inputs import Case, scene_text

FAMILY = "Bounds"

BIG = 12 * 2**30


def soup(n: int = 30_000, seed: int = 0, apart: bool = False):
    """``n`` separate small triangles scattered over the unit square (overlapping in places,
    or with ``apart`` each in its own cell of a grid): V (3n, 3) mm, F, UV."""
    rng = np.random.default_rng(seed)
    if apart:
        k = int(np.ceil(np.sqrt(n)))
        c = (np.stack(np.divmod(np.arange(n), k), 1)[:, None, :] + 0.5) / k
        T = c + (0.8 / k) * (rng.random((n, 3, 2)) - 0.5)
    else:
        c = rng.random((n, 1, 2))
        T = c + 0.01 * (rng.random((n, 3, 2)) - 0.5)
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    cw = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
    T[cw] = T[cw][:, ::-1]                  # every triangle counter-clockwise
    UV = T.reshape(-1, 2)
    V = np.c_[UV * 40.0, np.zeros(len(UV))]
    return V, np.arange(3 * n, dtype=np.int64).reshape(n, 3), UV


def soup_obj(n: int = 30_000, apart: bool = False) -> str:
    V, F, UV = soup(n, apart=apart)
    lines = ["v %.6f %.6f %.6f" % tuple(v) for v in V]
    lines += ["vt %.6f %.6f" % tuple(t) for t in UV]
    lines += ["f %d/%d %d/%d %d/%d" % (a + 1, a + 1, b + 1, b + 1, c + 1, c + 1) for a, b, c in F]
    return "\n".join(lines) + "\n"


def sparse(name: str, head: bytes, size: int = BIG):
    """A ``before`` hook: ``folder/name`` becomes ``head`` followed by zeros up to ``size``
    bytes (a sparse file: made at once, taking no disk)."""
    def make(folder: Path) -> None:
        with open(folder / name, "wb") as fh:
            fh.write(head)
            fh.truncate(size)
    return make


def gltf(nodes: list, scene_nodes: list | None = None) -> str:
    """A glTF (JSON) of one triangle, its buffer inline, with the node graph ``nodes``."""
    pos = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
    idx = struct.pack("<3H", 0, 1, 2) + b"\0\0"
    data = pos + idx
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(data).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0]},
                      {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "nodes": nodes,
        "scenes": [{"nodes": scene_nodes if scene_nodes is not None else [0]}],
        "scene": 0,
    }
    return json.dumps(doc)


def chain(depth: int) -> str:
    """Nodes 0 -> 1 -> ... -> depth-1, the last holding the mesh."""
    nodes = [{"children": [k + 1]} for k in range(depth - 1)] + [{"mesh": 0}]
    return gltf(nodes)


def instances(n: int) -> str:
    """One root with ``n`` children that all hold the same mesh."""
    return gltf([{"children": list(range(1, n + 1))}] + [{"mesh": 0} for _ in range(n)])


def doubling(levels: int) -> str:
    """A node graph whose every level names the next twice: 2**levels mesh instances from
    ``levels + 1`` nodes (what a tree walk expands)."""
    nodes = [{"children": [k + 1, k + 1]} for k in range(levels)] + [{"mesh": 0}]
    return gltf(nodes)


def glb(json_text: str, declared: int | None = None) -> bytes:
    """A GLB holding ``json_text`` (no binary chunk); ``declared`` overrides its length field."""
    j = json_text.encode()
    j += b" " * (-len(j) % 4)
    body = struct.pack("<I4s", len(j), b"JSON") + j
    total = 12 + len(body)
    return struct.pack("<4sII", b"glTF", 2, total if declared is None else declared) + body


def _little_disk(nbytes: int = 2**20):
    def setup(monkeypatch):
        import skinwrinkles.core.resources as r
        monkeypatch.setattr(r, "disk_free", lambda folder: nbytes)
    return setup


def _little_address_space(nbytes: int = 64 * 2**20):
    """What ``ulimit -v`` leaves once the interpreter is loaded (the real limit: test_bounds)."""
    def setup(monkeypatch):
        import skinwrinkles.core.resources as r
        monkeypatch.setattr(r, "address_space_left", lambda: nbytes)
    return setup


def _scene(mesh: str) -> str:
    return scene_text(mesh=mesh)


ANIM = ("hand",)

CASES = [
    Case("soup-30k", "a 30,000-triangle soup, overlapping (boundary crossings in O(n log n))",
         3, mesh=lambda: soup_obj(30_000), names_file=None, place="[mapping]",
         expect=("crosses itself",)),
    Case("soup-30k-apart", "a 30,000-triangle soup, triangles apart: mapped in seconds", 0,
         mesh=lambda: soup_obj(30_000, apart=True), fields=""),
    Case("sparse-obj", "a 12 GiB sparse file of zeros named .obj", 3, mesh=lambda: b"x",
         before=sparse("m.obj", b""), expect=("binary",)),
    Case("sparse-obj-after-text", "1,200 vertex lines (9.6 kB), then 12 GiB of zeros (.obj)", 3,
         mesh=lambda: b"x", before=sparse("m.obj", b"v 0 0 0\n" * 1200), expect=("binary",),
         place="line 1201"),
    Case("sparse-ply", "a 12 GiB sparse file of zeros named .ply", 3, mesh=lambda: b"x",
         mesh_name="m.ply", scene=_scene("m.ply"), before=sparse("m.ply", b""),
         expect=("not a PLY",), place="header"),
    Case("sparse-ply-header", "a PLY header declaring 10^9 vertices, then 12 GiB of zeros", 4,
         mesh=lambda: b"x", mesh_name="m.ply", scene=_scene("m.ply"), names_file=None,
         before=sparse("m.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex "
                       b"1000000000\nproperty float x\nproperty float y\nproperty float z\n"
                       b"end_header\n"), expect=("would need",)),
    Case("sparse-glb", "a 12 GiB sparse file of zeros named .glb", 3, mesh=lambda: b"x",
         mesh_name="m.glb", scene=_scene("m.glb"), before=sparse("m.glb", b""),
         expect=("not a GLB",), place="header"),
    Case("sparse-gltf", "a 12 GiB sparse file of zeros named .gltf", 3, mesh=lambda: b"x",
         mesh_name="m.gltf", scene=_scene("m.gltf"), before=sparse("m.gltf", b""),
         expect=("not a glTF",), place="header"),
    Case("obj-long-line", "an OBJ whose first line is 2 MiB long", 3,
         mesh=lambda: "v" + " 1" * 2**20 + "\n", expect=("longer than 1 MiB",), place="line 1"),
    Case("glb-length", "a GLB whose header declares more bytes than the file has", 3,
         mesh=lambda: glb(chain(1), declared=10**9), mesh_name="m.glb", scene=_scene("m.glb"),
         expect=("declares",), place="header"),
    Case("glb-no-json", "a GLB whose first chunk is not JSON", 3,
         mesh=lambda: glb(chain(1))[:16] + b"BIN\0" + glb(chain(1))[20:], mesh_name="m.glb",
         scene=_scene("m.glb"), expect=("JSON",), place="header"),
    Case("gltf-instances", "a glTF placing one mesh 1,000 times (1,000 node instances)", 3,
         mesh=lambda: instances(1000), mesh_name="m.gltf", scene=_scene("m.gltf"),
         expect=("1,000 times",), place="nodes"),
    Case("gltf-doubling", "a glTF of 41 nodes each naming the next twice (2^40 instances)", 3,
         mesh=lambda: doubling(40), mesh_name="m.gltf", scene=_scene("m.gltf"),
         expect=("times",), place="nodes"),
    Case("gltf-deep", "a glTF node chain 5,000 deep", 3, mesh=lambda: chain(5000),
         mesh_name="m.gltf", scene=_scene("m.gltf"), expect=("deep",)),
    Case("gltf-cycle", "a glTF node graph with a cycle", 3,
         mesh=lambda: gltf([{"children": [1]}, {"children": [0], "mesh": 0}]),
         mesh_name="m.gltf", scene=_scene("m.gltf"), expect=("cycle",)),
    Case("gltf-many-nodes", "a glTF of 20,000 nodes", 3,
         mesh=lambda: gltf([{"mesh": 0}] + [{} for _ in range(19_999)]),
         mesh_name="m.gltf", scene=_scene("m.gltf"), expect=("20,000 nodes",), place="nodes"),
    Case("gltf-bad-child", "a glTF node naming a child that does not exist", 3,
         mesh=lambda: gltf([{"children": [7], "mesh": 0}]), mesh_name="m.gltf",
         scene=_scene("m.gltf"), expect=("child",), place="nodes[0]"),
    Case("gltf-not-json", "a .gltf of text that is not JSON", 3, mesh=lambda: "{ nodes: [",
         mesh_name="m.gltf", scene=_scene("m.gltf"), expect=("JSON",)),
    # past the documented bound a frame count is a bad command line (2), refused before any work
    Case("animate-frames-limit", "animate --frames 1000000000", 2, command="animate",
         scene="hand", args=("--frames", "1000000000", "--quiet"), names_file=None,
         mesh=None, expect=("at most 100000",), place="--frames"),
    Case("export-frames-limit", "export --frames 1000000000", 2, command="export",
         scene="hand", args=("--frames", "1000000000", "--size", "64", "--quiet"),
         names_file=None, mesh=None, expect=("at most 100000",), place="--frames"),
    Case("animate-past-disk", "animate --frames 2000 with 1 MiB of free disk", 4,
         command="animate", scene="hand", mesh=None, names_file=None,
         args=("--frames", "2000", "--size", "64", "--quiet"), setup=_little_disk(),
         expect=("is free on",), place="--frames"),
    Case("export-past-disk", "export --frames 500 with 1 MiB of free disk", 4,
         command="export", scene="hand", mesh=None, names_file=None,
         args=("--frames", "500", "--size", "64", "--quiet"), setup=_little_disk(),
         expect=("is free on",), place="--frames"),
    Case("address-space", "fine --size 2048 under ulimit -v (64 MiB left to map)", 4,
         command="fine", scene="hand", mesh=None, names_file=None,
         args=("--size", "2048", "--quiet"), setup=_little_address_space(),
         expect=("would need",)),
    Case("address-space-export", "export --size 2048 under ulimit -v (64 MiB left to map)", 4,
         command="export", scene="hand", mesh=None, names_file=None,
         args=("--size", "2048", "--quiet"), setup=_little_address_space(),
         expect=("would need",), place="--size"),
    Case("address-space-mesh", "a 30,000-triangle OBJ under ulimit -v (1 MiB left to map)", 4,
         mesh=lambda: soup_obj(30_000), setup=_little_address_space(2**20), names_file=None,
         expect=("would need",)),
]
