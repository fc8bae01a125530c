"""The catalogue of bad inputs (issue 8): each gives one line and a documented exit code.

Every case builds its input in a temporary folder, runs the command line in
this process (``skinwrinkles.cli.main``) and checks the exit code of
:mod:`skinwrinkles.core.errors` (2 bad command line or scene, 3 bad input data, 4
refused for memory), that the message is one line naming the file, the place
and the fix, and that no traceback was printed. A few inputs are accepted on
purpose (a warning, or a documented repair); those check the exit code 0 and
the warning.

``python tests/test_bad_inputs.py`` prints the table of docs/bad-inputs.md.
"""

from __future__ import annotations

import contextlib
import io
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from skinwrinkles.cli import main

if __name__ == "__main__":
    # the families (tests/cases_*.py) import this file by its module name, so the table
    # is made by that module, not by this script's copy of it
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import test_bad_inputs
    print(test_bad_inputs.markdown_table())
    raise SystemExit(0)

# ----------------------------------------------------------------------------- inputs


def grid(n: int = 8, size_mm: float = 40.0):
    """A gently curved square sheet: V (n*n, 3) mm, F, UV (its own, one-to-one)."""
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    UV = np.stack([u.ravel(), v.ravel()], 1)
    V = np.c_[UV * size_mm, 2.0 * np.sin(UV[:, 0] * 3)]
    F = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            F += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return V, np.array(F, np.int64), UV


def obj_text(V, F, UV=None) -> str:
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in V]
    if UV is not None:
        lines += [f"vt {float(a)!r} {float(b)!r}" for a, b in UV]
        lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in f) for f in F]
    else:
        lines += ["f " + " ".join(str(i + 1) for i in f) for f in F]
    return "\n".join(lines) + "\n"


def vec(where: str = "near_uv = [0.5, 0.5]", how: str = "angle = 30.0", m: float = 0.5) -> str:
    return f"[[field.vectors]]\n{where}\n{how}\nmagnitude = {m}\n"


FIELDS = ('[[field]]\nname = "a"\n' + vec() + '[[field]]\nname = "b"\n'
          + vec(how="angle = -30.0"))


def scene_text(mesh: str = "m.obj", mapping: str = 'method = "planar"', fields: str = FIELDS,
               extra: str = "", size: int = 64) -> str:
    return (f'[scene]\nname = "t"\n[part]\nmesh = "{mesh}"\n[mapping]\n{mapping}\n'
            f"{fields}\n[fine]\nsize = {size}\n{extra}\n")


def wrinkle(control="[[0.25, 0.5], [0.4, 0.5], [0.6, 0.5], [0.75, 0.5]]", d=1.0, w=1.0) -> str:
    return (f'[[large.wrinkles]]\nname = "w"\ncontrol = {control}\n'
            f"depth = {d}\nwidth = {w}\n")


V0, F0, UV0 = grid()
GOOD_OBJ = obj_text(V0, F0, UV0)


def _with(V=None, F=None, UV=None, uv=True):
    V = V0 if V is None else V
    F = F0 if F is None else F
    UV = (UV0 if uv else None) if UV is None else UV
    return obj_text(V, F, UV)


def _relative_obj(V, F) -> str:
    """An OBJ whose faces count back from the last vertex (f -64 -63 -55 ...)."""
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in V]
    lines += ["f " + " ".join(str(i - len(V)) for i in f) for f in F]
    return "\n".join(lines) + "\n"


def ply_text(V, F) -> str:
    head = (f"ply\nformat ascii 1.0\nelement vertex {len(V)}\nproperty float x\n"
            f"property float y\nproperty float z\nelement face {len(F)}\n"
            "property list uchar int vertex_indices\nend_header\n")
    return (head + "".join(f"{x} {y} {z}\n" for x, y, z in V)
            + "".join(f"{len(f)} " + " ".join(map(str, f)) + "\n" for f in F))


def _nan_vertex():
    V = V0.copy()
    V[3, 1] = np.nan
    return _with(V=V)


def _inf_vertex():
    V = V0.copy()
    V[5, 2] = np.inf
    return _with(V=V)


def _zero_area():
    V = np.r_[V0, [[0.0, 0.0, 0.0]]]      # the same place as vertex 0
    UV = np.r_[UV0, [[0.0, 0.0]]]
    return _with(V=V, F=np.r_[F0, [[0, 1, len(V0)]]], UV=UV)


def _non_manifold():
    # a fin on an inside edge: three triangles share edge (9, 18)
    V = np.r_[V0, [[10.0, 8.0, 15.0]]]
    UV = np.r_[UV0, [[0.3, 0.3]]]
    return _with(V=V, F=np.r_[F0, [[9, 18, len(V0)]]], UV=UV)


def _components():
    V = np.r_[V0, V0 + [60.0, 0.0, 0.0]]
    return obj_text(V, np.r_[F0, F0 + len(V0)])


def _uv(fn):
    def make():
        UV = UV0.copy()
        fn(UV)
        return _with(UV=UV)
    return make


def _folded_sheet():
    # the sheet's right half folded back over its left half: a planar projection folds
    V = V0.copy()
    right = V[:, 0] > 20.0
    V[right, 0] = 40.0 - V[right, 0] + 0.5
    V[right, 2] = 5.0 + (V[right, 0] - 20.0) * 0.01
    return _with(V=V, uv=False)


# ----------------------------------------------------------------------------- cases


@dataclass
class Case:
    """One bad input: what it is, how to make it, what it must give."""

    id: str
    what: str
    code: int
    command: str = "map"
    mesh: Callable[[], str | bytes] | None = (lambda: GOOD_OBJ)
    scene: str | None = None           # scene text; default scene_text()
    args: tuple = ()
    expect: tuple = ()                 # substrings of the error line (or warning)
    place: str | None = None           # the place the line must name
    names_file: str | None = "auto"    # the file the line must name; "auto": mesh or scene
    setup: Callable | None = None      # setup(monkeypatch) before the run
    xfail: str | None = None           # a known bug in a module this file may not fix
    mesh_name: str = "m.obj"           # the mesh file's name (its extension picks the format)
    mapping: str = 'method = "planar"'  # the default scene's [mapping] lines
    fields: str = FIELDS                # ... its [[field]] tables
    extra: str = ""                     # ... and anything after [fine]
    # hooks for the families in cases_*.py (output folders, error families, scale):
    argv: Callable[[Path], list] | None = None    # argv(folder) instead of the default line
    before: Callable[[Path], None] | None = None  # before(folder): e.g. plant files in out/
    check: Callable[[Path], None] | None = None   # check(folder): more assertions after the run


HAND = (Path(__file__).resolve().parents[1] / "src/skinwrinkles/scenes/hand.toml")


def _hand(replace: dict | None = None, append: str = "") -> str:
    t = HAND.read_text()
    for a, b in (replace or {}).items():
        assert a in t, a
        t = t.replace(a, b, 1)
    return t + append


def _little_memory(monkeypatch, nbytes: int = 3 * 2**30):
    import skinwrinkles.core.resources as r
    monkeypatch.setattr(r, "available_memory", lambda: nbytes)


NO_PRESET = {'preset = "fist_spread"': 'preset = ""'}

CASES = [
    # --- mesh files
    Case("missing-file", "mesh file does not exist", 3, mesh=None,
         expect=("no such file",)),
    Case("empty-file", "empty mesh file", 3, mesh=lambda: "", expect=("empty",)),
    Case("binary-obj", "binary data named .obj", 3, mesh=lambda: bytes(range(256)) * 8,
         expect=("binary",)),
    Case("nan-vertex", "OBJ with a NaN coordinate", 3, mesh=_nan_vertex,
         expect=("NaN or infinite",), place="vertex 3"),
    Case("inf-vertex", "OBJ with an infinite coordinate", 3, mesh=_inf_vertex,
         expect=("NaN or infinite",), place="vertex 5"),
    Case("ply-ok", "an ASCII PLY: accepted", 0, mesh=lambda: ply_text(V0, F0), mesh_name="m.ply"),
    Case("ply-truncated", "a PLY cut off part-way (trimesh reads what is there)", 3,
         mesh=lambda: ply_text(V0, F0)[:-200], mesh_name="m.ply",
         expect=("declares 98 faces but only",), place="header"),
    Case("ply-2-corner-face", "a PLY face with 2 corners (trimesh drops it)", 3,
         mesh=lambda: ply_text(V0, F0).replace("3 0 1 9\n", "2 0 1\n", 1), mesh_name="m.ply",
         expect=("declares 98 faces but only 97",), place="header"),
    Case("ply-index-out-of-range", "a PLY face index past the last vertex", 3,
         mesh=lambda: ply_text(V0, np.r_[F0, [[0, 1, 999]]]), mesh_name="m.ply",
         expect=("999",), place="face 98"),
    Case("unit-mistake", "a 40 mm sheet read with unit = \"m\" (40 m across): a warning", 0,
         scene=scene_text().replace('mesh = "m.obj"', 'mesh = "m.obj"\nunit = "m"'),
         expect=("is part.unit = \"m\" the unit of the file?",)),
    Case("huge-coordinate", "a coordinate of 1e300 (finite, but areas overflow)", 3,
         mesh=lambda: _with(V=np.where(np.arange(len(V0))[:, None] == 7, 1e300, V0)),
         expect=("past 1000 km",), place="vertex 7"),
    Case("bad-vt", "a texture coordinate line 'vt 0.5 x'", 3,
         mesh=lambda: GOOD_OBJ.replace("\nvt ", "\nvt 0.5 x\nvt ", 1), expect=("not numeric",),
         place="line 65"),
    Case("index-out-of-range", "face index past the last vertex", 3,
         mesh=lambda: GOOD_OBJ + "f 1 2 999\n", expect=("999", "out of range"),
         place="line 227"),
    Case("negative-index-out-of-range", "negative (relative) index past the first vertex", 3,
         mesh=lambda: GOOD_OBJ + "f -1 -2 -999\n", expect=("-999",), place="line 227"),
    Case("negative-index-ok", "negative (relative) indices in range: accepted", 0,
         mesh=lambda: _relative_obj(V0, F0)),
    Case("face-1-vertex", "a face with 1 vertex", 3, mesh=lambda: GOOD_OBJ + "f 1\n",
         expect=("1 corner",), place="line 227"),
    Case("face-2-vertices", "a face with 2 vertices", 3, mesh=lambda: GOOD_OBJ + "f 1 2\n",
         expect=("2 corner",), place="line 227"),
    Case("zero-area", "a zero-area triangle (two corners at one point)", 3, mesh=_zero_area,
         expect=("zero area",), place="face 98"),
    Case("repeated-corner", "a triangle using one vertex twice", 3,
         mesh=lambda: _with(F=np.r_[F0, [[4, 4, 5]]]), expect=("zero area",), place="face 98"),
    Case("unused-vertex", "a vertex in no triangle, mapped by LSCM then wrinkled: accepted", 0,
         command="large", mesh=lambda: "v 500 500 500\n" + _relative_obj(V0, F0),
         mapping='method = "planar"\nminimize = "lscm"', extra=wrinkle()),
    Case("duplicate-triangle", "the same triangle twice: accepted with a warning", 0,
         mesh=lambda: _with(F=np.r_[F0, F0[:1]]), expect=("1 duplicate triangle",)),
    Case("non-manifold", "an edge shared by three triangles: warned, then its map folds", 3,
         mesh=_non_manifold, mapping='method = "uv"\nminimize = "none"',
         expect=("non-manifold edge", "folds")),
    Case("components", "two separate pieces, a direction vector on one only", 2,
         mesh=_components, expect=("connected part", "no direction vector"),
         place="field[0] ('a')"),
    Case("components-ok", "two separate pieces, a vector on each: accepted", 0,
         mesh=_components,
         fields=('[[field]]\nname = "a"\n' + vec("vertex = 27") + vec("vertex = 91")
                 + '[[field]]\nname = "b"\n' + vec("vertex = 27", "angle = -30.0")
                 + vec("vertex = 91", "angle = -30.0"))),
    Case("no-uvs", "method = \"uv\" on a mesh without UVs", 3, mesh=lambda: _with(uv=False),
         mapping='method = "uv"', expect=("no texture coordinates",), place="mapping.method"),
    Case("nan-uvs", "a NaN texture coordinate", 3,
         mesh=_uv(lambda UV: UV.__setitem__((10, 0), np.nan)), mapping='method = "uv"',
         expect=("NaN or infinite",), place="vertex 10"),
    Case("overlapping-uvs", "UVs where one vertex crosses its neighbours (minimize = none)", 3,
         mesh=_uv(lambda UV: UV.__setitem__(10, UV[20] + 0.01)),
         mapping='method = "uv"\nminimize = "none"', expect=("folds", "flipped", "s.toml: [mapping]"),
         place="[mapping]"),
    Case("overlapping-uvs-harmonic", "the same UVs with minimize = harmonic: still the "
         "file's UVs, unchanged (issue 12), so they fold", 3,
         mesh=_uv(lambda UV: UV.__setitem__(10, UV[20] + 0.01)), mapping='method = "uv"',
         expect=("folds", "used unchanged"), place="[mapping]"),
    Case("flipped-uvs", "mirrored UVs (every triangle clockwise): accepted, one-to-one", 0,
         mesh=_uv(lambda UV: UV.__setitem__((slice(None), 0), 1.0 - UV[:, 0])),
         mapping='method = "uv"\nminimize = "none"'),
    Case("uvs-outside-square", "UVs in [-0.5, 1.5]: outside the UDIM tiles, not rescaled "
         "(issue 12)", 3,
         mesh=_uv(lambda UV: UV.__setitem__(slice(None), UV * 2 - 0.5)),
         mapping='method = "uv"\nminimize = "none"', expect=("outside the UDIM tiles",),
         place="mapping.method"),
    Case("folding-map", "a sheet folded over itself, planar projection", 3,
         mesh=_folded_sheet, mapping='method = "planar"\naxis = [0.0, 0.0, 1.0]\nminimize = "none"',
         expect=("folds", "s.toml: [mapping]"), place="[mapping]"),
    # --- direction vectors
    Case("vector-vertex-missing", "a direction vector at vertex 9999 of 64", 2,
         fields=FIELDS.replace("near_uv = [0.5, 0.5]", "vertex = 9999", 1),
         expect=("9999", "out of range"), place="field[0] ('a').vectors[0].vertex"),
    Case("vector-vertex-negative", "a direction vector at vertex -5", 2,
         fields=FIELDS.replace("near_uv = [0.5, 0.5]", "vertex = -5", 1),
         expect=("-5",), place="field[0].vectors[0].vertex"),
    Case("vector-point-far", "near_point 1 km away (a unit mistake)", 2,
         fields=FIELDS.replace("near_uv = [0.5, 0.5]", "near_point = [1e6, 0.0, 0.0]", 1),
         expect=("farther than the part is across",),
         place="field[0] ('a').vectors[0].near_point"),
    Case("magnitude-above-1", "magnitude 1.5", 2,
         fields=FIELDS.replace("magnitude = 0.5", "magnitude = 1.5", 1),
         expect=("1.5", "out of range"), place="field[0].vectors[0].magnitude"),
    Case("magnitude-negative", "magnitude -0.1", 2,
         fields=FIELDS.replace("magnitude = 0.5", "magnitude = -0.1", 1),
         expect=("-0.1",), place="field[0].vectors[0].magnitude"),
    Case("direction-zero", "direction = [0, 0]", 2,
         fields=FIELDS.replace("angle = 30.0", "direction = [0.0, 0.0]", 1),
         expect=("zero vector",), place="field[0].vectors[0]"),
    Case("direction-nan", "direction = [nan, 1]", 2,
         fields=FIELDS.replace("angle = 30.0", "direction = [nan, 1.0]", 1),
         expect=("finite",), place="field[0].vectors[0].direction[0]"),
    Case("near-uv-wrong-tile", "near_uv = [2.5, 0.5] (tile 1003) on a part whose UVs are in "
         "tile 1002", 2,
         mesh=lambda: _with(UV=UV0 * 0.9 + [1.05, 0.05]), mapping='method = "uv"',
         fields=FIELDS.replace("near_uv = [0.5, 0.5]", "near_uv = [2.5, 0.5]", 1),
         expect=("UDIM tile 1003", "tile(s) 1002"), place="field[0] ('a').vectors[0].near_uv"),
    Case("uvs-across-tiles", "UVs in [0, 1.5]: islands across the border of tiles 1001 and "
         "1002", 3,
         mesh=lambda: _with(UV=UV0 * 1.5), mapping='method = "uv"',
         expect=("UDIM tile border", "1001, 1002"), place="mapping.method"),
    Case("field-direction-zero", "a [[field]] direction = [0, 0, 0] (one 3D direction)", 2,
         fields='[[field]]\nname = "a"\ndirection = [0.0, 0.0, 0.0]\n' + FIELDS,
         expect=("zero length",), place="field[0]"),
    Case("field-direction-along-normal", "direction = [0, 0, 1] on a flat sheet in the "
         "xy plane: along the normal everywhere", 2, command="fine", args=("--quiet",),
         mesh=lambda: _with(V=np.c_[V0[:, :2], np.zeros(len(V0))]),
         fields='[[field]]\nname = "a"\ndirection = [0.0, 0.0, 1.0]\n' + FIELDS,
         expect=("along the surface normal at every vertex",),
         place="field[0] ('a').direction"),
    Case("all-zero-field", "every magnitude 0 (an all-zero field)", 2, command="fine",
         args=("--quiet",), fields=FIELDS.replace("magnitude = 0.5", "magnitude = 0.0"),
         expect=("every direction vector is zero",), place="field[0] ('a')"),
    Case("no-fields", "a scene without [[field]] tables", 2, command="fine", args=("--quiet",),
         fields="", expect=("no direction field",), place="field"),
    # --- large-scale wrinkles
    Case("bezier-outside", "a Bezier control point at v = 1.5", 2, command="large",
         extra=wrinkle("[[0.25, 0.5], [0.4, 1.5], [0.6, 0.5], [0.75, 0.5]]"),
         expect=("outside the texture space",), place="large.wrinkles[0]"),
    Case("bezier-3-points", "a Bezier curve with 3 control points", 2, command="large",
         extra=wrinkle("[[0.25, 0.5], [0.4, 0.5], [0.6, 0.5]]"), expect=("exactly 4",),
         place="large.wrinkles[0]"),
    Case("depth-zero", "wrinkle depth d = 0", 2, command="large", extra=wrinkle(d=0.0),
         expect=("out of range (0.0",), place="large.wrinkles[0].depth"),
    Case("depth-negative", "wrinkle depth d = -1", 2, command="large", extra=wrinkle(d=-1.0),
         expect=("-1.0",), place="large.wrinkles[0].depth"),
    Case("width-zero", "wrinkle width w = 0", 2, command="large", extra=wrinkle(w=0.0),
         expect=("out of range (0.0",), place="large.wrinkles[0].width"),
    Case("width-negative", "wrinkle width w = -2", 2, command="large", extra=wrinkle(w=-2.0),
         expect=("-2.0",), place="large.wrinkles[0].width"),
    Case("width-tiny", "w = 0.001 mm: the refinement would pass large.max_triangles", 4,
         command="large", extra="[large]\nmax_triangles = 100000\n" + wrinkle(w=0.001),
         expect=("max_triangles = 100,000",),
         place="large.refine_fraction", names_file=None),
    # --- scene files
    Case("unknown-key", "a misspelt key (fine.sizee)", 2, mesh=None,
         scene=scene_text(extra="").replace("size = 64", "sizee = 64"),
         expect=("unknown key 'sizee'", "did you mean 'size'"), place="fine.sizee"),
    Case("unknown-section", "a misspelt section [finee]", 2, mesh=None,
         scene=scene_text() + "[finee]\nsize = 3\n", expect=("did you mean [fine]",),
         place="finee"),
    Case("wrong-type", 'seed = "zero"', 2, mesh=None,
         scene=scene_text().replace('name = "t"', 'name = "t"\nseed = "zero"'),
         expect=("expected an integer",), place="scene.seed"),
    Case("out-of-range", "fine.size = 3", 2, command="fine", mesh=None,
         scene=scene_text(size=3), expect=("out of range [16, 16384]",), place="fine.size"),
    Case("mm-min-over-max", "fine.wo_min_mm above fine.wo_max_mm (furrows in mm)", 2,
         mesh=None, scene=scene_text(extra="units = \"mm\"\nwo_min_mm = 3.0\nwo_max_mm = 2.0"),
         expect=("wo_min_mm is larger than fine.wo_max_mm",), place="fine"),
    Case("pattern-size-small", "fine.pattern_size = 8 (the furrows' grid)", 2, mesh=None,
         scene=scene_text(extra="pattern_size = 8"), expect=("at least 16",), place="fine"),
    Case("bad-choice", 'mapping.method = "spherical"', 2, mesh=None,
         scene=scene_text(mapping='method = "spherical"'), expect=("not one of",),
         place="mapping.method"),
    Case("name-with-slash", 'scene.name = "../../elsewhere" (it names output folders)', 2,
         mesh=None, scene=scene_text().replace('name = "t"', 'name = "../../elsewhere"'),
         expect=("cannot be part of a file name",), place="scene"),
    Case("toml-syntax", "a TOML syntax error", 2, mesh=None, scene=scene_text() + "[fine\n",
         expect=("not valid TOML",)),
    Case("scene-not-text", "a scene file of binary bytes", 2, mesh=None, scene=b"\xff\xfe\x00x",
         expect=("cannot be read",)),
    Case("scene-missing", "a scene path that does not exist", 2, mesh=None, scene="(missing)",
         expect=("no such scene file",)),
    Case("part-both", "part.bundled and part.mesh both given", 2, mesh=None,
         scene=scene_text().replace('mesh = "m.obj"', 'mesh = "m.obj"\nbundled = "hand"'),
         expect=("exactly one of part.bundled and part.mesh",), place="part"),
    Case("unknown-part", 'part.bundled = "tail"', 2, mesh=None,
         scene=scene_text().replace('mesh = "m.obj"', 'bundled = "tail"'),
         expect=("unknown bundled part 'tail'",), place="part.bundled"),
    # --- command line
    Case("size-out-of-range", "fine --size 99999", 2, command="fine", mesh=None, scene="hand",
         args=("--size", "99999"), expect=("--size 99999",), place="--size", names_file=None),
    Case("out-is-a-file", "--out names an existing file", 2, mesh=None, scene="hand",
         args=("--out-file",), expect=("not a folder",), names_file="out"),
    Case("out-unwritable", "--out where no folder can be made (/proc/...)", 2, mesh=None,
         scene="hand", args=("--out-proc",), expect=("cannot write the output folder",),
         names_file=None),
    Case("animate-size", "animate --size 5 (below 16)", 2, command="animate", mesh=None,
         scene="hand", args=("--size", "5", "--frames", "1", "--quiet"),
         expect=("out of range [16, 16384]",), place="--size", names_file=None),
    Case("forehead-fit-empty", "forehead --fit , (no wrinkle counts)", 2, command="forehead",
         mesh=None, scene="(none)", args=("--fit", ","), expect=("not a list of numbers",),
         place="--fit", names_file=None),
    Case("multipart-unknown-scene", '[multipart] from_scene = "nosuch"', 2, command="fine",
         mesh=None, args=("--quiet", "--size", "64"),
         scene=_hand(append='\n[multipart]\nfrom_scene = "nosuch"\n'),
         expect=("neither a scene file nor a bundled scene",), place="multipart.from_scene"),
    # --- memory
    Case("too-much-memory", "fine --size 16384 with 3 GiB available", 4, command="fine",
         mesh=None, scene="hand", args=("--size", "16384", "--quiet"),
         expect=("6.2 GiB", "3.0 GiB is available"), place="fine.size",
         setup=_little_memory),
    Case("mesh-too-large", "a mesh to map with 1 GiB available (estimate 12.6 MiB)", 4,
         mesh=lambda: _with(), setup=lambda mp: _little_memory(mp, 2**30 + 2**17),
         expect=("m.obj: mapping a mesh of 98 triangles would need about 12.6 MiB",),
         names_file=None),
    # --- animation
    Case("bone-not-in-rig", "a keyframe rotating a bone the rig does not have", 2,
         command="animate", mesh=None, args=("--frames", "2", "--quiet", "--no-heights"),
         scene=_hand(NO_PRESET, "\n[[animation.keyframes]]\ntime = 0.0\n"
                     "rotations = {nosuchbone = [10.0, 0.0, 0.0]}\n"),
         expect=("nosuchbone",), place="animation.keyframes[0].rotations.nosuchbone"),
    Case("muscle-on-skeleton", "a muscle activation in a skeleton animation", 2,
         command="animate", mesh=None, args=("--frames", "2", "--quiet", "--no-heights"),
         scene=_hand(NO_PRESET, "\n[[animation.keyframes]]\ntime = 0.0\n"
                     "activations = {frontalis = 0.5}\n"),
         expect=("frontalis",), place="animation.keyframes[0].activations.frontalis"),
    Case("skeleton-on-mesh-file", "a skeleton animation of a mesh file (no bones)", 2,
         command="animate", args=("--frames", "2", "--quiet", "--no-heights"),
         extra='[animation]\nkind = "skeleton"\npreset = "fist"\n',
         expect=("has no bones", "kind = \"cache\""), names_file=None),
    # --- masks (the [[mask]] tables)
    Case("mask-no-source", "a [[mask]] with neither image nor group", 2, command="fine",
         args=("--quiet",), extra='[[mask]]\nname = "m"\ndepth = 0.5\n',
         expect=("exactly one of mask.image and mask.group",), place="mask[0]"),
    Case("mask-unknown-group", "a mask's group the groups file does not have", 2,
         command="fine", args=("--quiet",),
         before=lambda d: np.savez(d / "g.npz", group__top=np.arange(8)),
         extra='[[mask]]\ngroup = "lips"\ngroups = "g.npz"\ndepth = 0.5\n',
         expect=("no group 'lips'", "top"), place="mask[0].group"),
    Case("mask-channel-no-colours", "a vertex colour mask on an OBJ without colours", 3,
         command="fine", args=("--quiet",),
         extra='[[mask]]\nchannel = "r"\ndepth = 0.5\n',
         expect=("no vertex colours",), place="mask[0].channel"),
    Case("mask-image-missing", "a mask image that does not exist", 3, command="fine",
         args=("--quiet",), extra='[[mask]]\nimage = "no-such.png"\ndepth = 0.5\n',
         expect=("mask image",), place="mask[0].image", names_file=None),
]


# ----------------------------------------------------------------------------- running

def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """Run the command line here; (exit code, stdout, stderr). A traceback is code 1."""
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 2
    except Exception:
        err.write("Traceback (most recent call last):\n" + traceback.format_exc())
        code = 1
    return int(code), out.getvalue(), err.getvalue()


def prepare_case(case: Case, folder: Path) -> tuple[list[str], Path | None, Path]:
    """Write the case's files into ``folder``; (argv, mesh path or None, scene path)."""
    mesh_path = folder / case.mesh_name
    if case.mesh is not None:
        data = case.mesh()
        if isinstance(data, bytes):
            mesh_path.write_bytes(data)
        else:
            mesh_path.write_text(data)
    if case.scene in ("hand", "(none)"):   # a bundled scene, or a command without one
        scene = Path("hand")
    elif case.scene == "(missing)":
        scene = folder / "no-such-scene.toml"
    else:
        scene = folder / "s.toml"
        text = case.scene
        if text is None:
            text = scene_text(mesh=case.mesh_name, mapping=case.mapping, fields=case.fields,
                              extra=case.extra)
        if isinstance(text, bytes):
            scene.write_bytes(text)
        else:
            scene.write_text(text)
    out = folder / "out"
    args = list(case.args)
    if "--out-proc" in args:            # a folder no one can create (even root)
        args.remove("--out-proc")
        out = Path("/proc/skinwrinkles-no-such-folder")
    if "--out-file" in args:
        args.remove("--out-file")
        out = folder / "a-file"
        out.write_text("not a folder")
    argv = [case.command, *([] if case.scene == "(none)" else [str(scene)]), "--out", str(out),
            *args]
    if case.command == "map":
        argv.append("--no-pictures")
    if case.argv is not None:
        argv = [str(a) for a in case.argv(folder)]
    if case.before is not None:
        case.before(folder)
    return argv, (mesh_path if (case.mesh is not None or case.scene is None) else None), scene


def families() -> dict[str, list[Case]]:
    """Every family of the catalogue: this file's cases, then each ``tests/cases_*.py``
    module's ``FAMILY`` (its title) and ``CASES``."""
    import importlib
    out = {"Mesh files, scenes and command lines": CASES}
    here = Path(__file__).resolve().parent
    sys.path.insert(0, str(here))
    try:
        for p in sorted(here.glob("cases_*.py")):
            mod = importlib.import_module(p.stem)
            out[mod.FAMILY] = list(mod.CASES)
    finally:
        sys.path.remove(str(here))
    return out


ALL_CASES = [c for cs in families().values() for c in cs]


def _listing(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))} if folder.exists() else {}


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.xfail(reason=c.xfail))
                                  if c.xfail else c for c in ALL_CASES],
                         ids=[c.id for c in ALL_CASES])
def test_bad_input(case: Case, tmp_path, monkeypatch):
    if case.setup is not None:
        case.setup(monkeypatch)
    argv, mesh, scene = prepare_case(case, tmp_path)
    out_before = _listing(tmp_path / "out")
    code, out, err = run_cli(argv)
    if case.check is not None:
        case.check(tmp_path)
    assert "Traceback" not in err, err
    assert code == case.code, (code, err)
    lines = [l for l in err.splitlines() if l.strip()]
    if case.code == 0:
        for s in case.expect:   # the warnings of accepted inputs
            assert any(s in l and "warning" in l for l in lines), (s, err)
        assert not any(": error:" in l for l in lines), err
        return
    errors = [l for l in lines if ": error:" in l]
    assert len(errors) == 1, err                      # exactly one error line ...
    line = errors[0]
    assert lines[-1] == line                          # ... and it is the last thing said
    assert line.startswith(f"skinwrinkles {case.command}: error: "), line
    assert "(fix: " in line and line.endswith(")"), line
    for s in case.expect:
        assert s in err, (s, err)
    if case.place is not None:
        assert f": {case.place}:" in line, (case.place, line)
    if case.names_file == "auto":
        named = mesh if mesh is not None and case.code == 3 else scene
        assert str(named) in line, (named, line)
    elif case.names_file == "out":
        assert str(tmp_path / "a-file") in line
    # nothing was written on failure (a planted out/ is left as it was)
    assert _listing(tmp_path / "out") == out_before


def test_refused_before_allocating(tmp_path, monkeypatch):
    """The 16384 x 16384 carve is refused with its estimate before any large array exists."""
    import tracemalloc
    _little_memory(monkeypatch)
    tracemalloc.start()
    try:
        code, _, err = run_cli(["fine", "hand", "--size", "16384", "--out", str(tmp_path / "o"),
                                "--quiet"])
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert code == 4, err
    assert peak < 200 * 2**20, peak / 2**20     # one 16384^2 float64 image alone is 2 GiB


def test_estimate_covers_the_measured_peak(tmp_path):
    """carving_bytes is not below what carving and writing really hold (tracemalloc, 256^2),
    written as ``fine`` writes its maps (strip by strip, each map with its preview)."""
    import tracemalloc

    from skinwrinkles.commands.fine import _write_maps
    from skinwrinkles.session.carving import carve_scene
    from skinwrinkles.core.resources import carving_bytes
    from skinwrinkles.scene import load_scene
    scene = load_scene("hand")
    size = 256

    class Out:
        def path(self, name):
            return tmp_path / name

    def carve_and_write(size):
        cs = carve_scene(scene, size=size)
        _write_maps(Out(), cs.part.heights(), "sum", 3.0, cs.part.wrap_u, exr=False)
        assert (tmp_path / "normal.png").stat().st_size > 0

    # warm up at a small size first: run alone on a cold numba cache, tracemalloc would
    # otherwise count first imports and JIT compilation (~35 MB), which carving_bytes is
    # not about; the peak after a warm-up equals that of a repeated 256^2 run
    carve_and_write(32)
    tracemalloc.start()
    try:
        carve_and_write(size)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert carving_bytes(size, 2) >= 0.9 * peak, (carving_bytes(size, 2), peak)


def test_warnings_name_the_file(tmp_path):
    """Non-manifold edges and duplicates are warnings that name the mesh file."""
    (tmp_path / "m.obj").write_text(_with(F=np.r_[F0, F0[:2]]))
    (tmp_path / "s.toml").write_text(scene_text())
    code, _, err = run_cli(["map", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                            "--no-pictures"])
    assert code == 0, err
    assert f"skinwrinkles: warning: {tmp_path / 'm.obj'}: 2 duplicate triangle(s)" in err


def markdown_table() -> str:
    """The table of docs/bad-inputs.md: each case run now, with what it gave."""
    rows = []
    for title, cases in families().items():
        rows += _family_table(title, cases)
    return "\n".join(rows).strip()


def _family_table(title: str, cases: list[Case]) -> list[str]:
    import tempfile
    rows = ["", f"### {title} ({len(cases)})", "",
            "| input | command | exit | what it gave |", "| --- | --- | --- | --- |"]
    for case in cases:
        mp = pytest.MonkeyPatch()
        try:
            if case.setup is not None:
                case.setup(mp)
            with tempfile.TemporaryDirectory() as d:
                argv, _, _ = prepare_case(case, Path(d))
                code, _, err = run_cli(argv)
                msg = [l for l in err.splitlines() if ": error:" in l or "warning" in l]
                text = (msg[-1] if msg else "(ok)").replace(d, "DIR").replace("|", "\\|")
                text = text.replace(str(HAND.parent), "SCENES")
        finally:
            mp.undo()
        rows.append(f"| {case.what} | `{case.command}` | {code} | {text} |")
    return rows





# ----------------------------------------------------------------------------- scale

def _child_run(cmd: list[str]) -> tuple[int, float, str]:
    """Run a command in a child process: (exit code, its peak RSS in GiB, stderr)."""
    import subprocess
    p = subprocess.run(["/usr/bin/time", "-f", "MAXRSS %M", *cmd], capture_output=True,
                       text=True, timeout=900)
    kb = [int(l.split()[1]) for l in p.stderr.splitlines() if l.startswith("MAXRSS ")]
    return p.returncode, (kb[-1] * 1024 / 2**30 if kb else float("nan")), p.stderr


EXE = str(Path(sys.executable).with_name("skinwrinkles"))


@pytest.mark.slow
def test_largest_height_field_works_within_its_estimate_or_is_refused(tmp_path):
    """fine --size 8192 for real: it runs below its up-front estimate, or is refused (exit 4)."""
    from skinwrinkles.core.resources import _RESERVE, available_memory, carving_bytes
    need = carving_bytes(8192)
    fits = need + _RESERVE <= available_memory()
    code, peak, err = _child_run([EXE, "fine", "hand", "--size", "8192", "--out",
                                  str(tmp_path / "o"), "--quiet"])
    if not fits:
        assert code == 4 and "8192 x 8192 would need" in err, err[-500:]
        return
    assert code == 0, err[-1000:]
    assert peak * 2**30 <= need + _RESERVE, (peak, need / 2**30)


@pytest.mark.slow
def test_a_quarter_million_triangle_face_maps_and_wrinkles(tmp_path):
    """The bundled face subdivided to 257,280 triangles: map and large both run, < 4 GiB."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    try:
        from bench_scale import make_face
    finally:
        sys.path.pop(0)
    scene = str(make_face(tmp_path, 3))
    for cmd in (["map", scene, "--out", str(tmp_path / "map"), "--no-pictures"],
                ["large", scene, "--out", str(tmp_path / "large"), "--edits", "1"]):
        code, peak, err = _child_run([EXE, *cmd])
        assert code == 0, err[-1000:]
        assert peak < 4.0, (cmd[0], peak)
    uv = np.load(tmp_path / "map" / "uv.npy")
    assert uv.shape == (129_406, 2) and np.isfinite(uv).all()
