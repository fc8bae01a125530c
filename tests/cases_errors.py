"""Error families (issue 16, findings 5 and 7): every user error is one line.

Each case is a row of docs/bad-inputs.md, run by ``tests/test_bad_inputs.py``:
the exact exit code, one ``skinwrinkles CMD: error: FILE: PLACE: PROBLEM (fix: FIX)``
line last, no traceback, the output folder as it was. The families:

* nesting deep enough to recurse (a TOML document or a ``--set`` value 50,000 deep: past any recursion limit a test process may have set, such as mypy's 16,384);
* ``--set`` paths that descend into a number or a string;
* camera and render values that overflow, or that the GL driver refuses
  (``render.samples = 8`` on llvmpipe, which allows 4);
* OS errors, by errno, naming the file: a name too long, a file-size limit
  (EFBIG), a full disk (ENOSPC, also where the error names no file), a
  read-only disk, permission denied on reading (not "cannot write") and on
  writing, a folder, a FIFO or a device where a file is expected;
* ``--frames`` values that cannot be allocated, and running out of memory;
* finding 7: ``compare --vmax`` 0, negative, NaN, infinite; a mesh 1e-20 mm
  across; two vectors on one vertex (a warning: see :mod:`cases_errors`'s note);
  control characters in file names, escaped.

The OS errors that only a real limit gives (``ulimit -f``, ``ulimit -v``, no EGL
vendor, numba's cache) run in child processes in ``tests/test_cli_errors.py``.
Some cases here raise the errno from the writer (``numpy.save``) or the reader
(``open``) instead: the files and the folder are real, the errno is what the
kernel would say (root, as the tests often run, never gets EACCES).
"""

from __future__ import annotations

import builtins
import errno
import io
import os
from pathlib import Path

import numpy as np

from test_bad_inputs import GOOD_OBJ, V0, Case, _with, scene_text, vec

FAMILY = "Error families"


def _deep_toml(n: int = 50_000, inline: bool = False) -> str:
    value = "{a = " * n + "1" + "}" * n if inline else "[" * n + "1" + "]" * n
    return scene_text() + f"\n[render]\nbackground = {value}\n"


def _render(folder: Path, *sets: str, command: str = "render") -> list:
    argv = [command, "hand", "--out", folder / "out", "--frames", "1", "--size", "16",
            "--texture-size", "16"]
    if command == "render":
        argv.append("--no-video")
    for s in sets:
        argv += ["--set", s]
    return argv


def _map(folder: Path, out: Path | None = None, scene: str = "s.toml") -> list:
    return ["map", folder / scene, "--out", out or folder / "out", "--no-pictures"]


def _save_raises(exc):
    """setup: numpy.save (the map's uv.npy writer) raises ``exc(file)``."""
    def setup(monkeypatch):
        def fake(file, arr, *a, **k):
            raise exc(file)
        monkeypatch.setattr(np, "save", fake)
    return setup


def _reading_denied(name: str):
    """setup: opening ``name`` for reading is refused with EACCES, as for chmod 000."""
    def setup(monkeypatch):
        real = builtins.open

        def fake(file, mode="r", *a, **k):
            if isinstance(file, (str, os.PathLike)) and str(file).endswith(name) \
                    and not any(c in mode for c in "wax+"):
                raise PermissionError(errno.EACCES, "Permission denied", str(file))
            return real(file, mode, *a, **k)
        monkeypatch.setattr(builtins, "open", fake)
        monkeypatch.setattr(io, "open", fake)
    return setup


def _fifo(name: str):
    def before(folder: Path) -> None:
        os.mkfifo(folder / name)
    return before


def _link_dev_zero(name: str):
    def before(folder: Path) -> None:
        (folder / name).symlink_to("/dev/zero")
    return before


def _folder(name: str):
    def before(folder: Path) -> None:
        (folder / name).mkdir()
    return before


LONG = "x" * 300
SAME_VERTEX = ('[[field]]\nname = "a"\n' + vec("vertex = 27") + vec("vertex = 27", "angle = 60.0")
               + '[[field]]\nname = "b"\n' + vec(how="angle = -30.0"))
NO_FILE = dict(names_file=None)

CASES = [
    # --- nesting deep enough to recurse
    Case("toml-nested-50000", "a scene with an array nested 50,000 deep", 2,
         scene=_deep_toml(), expect=("nested too deeply",)),
    Case("toml-inline-nested-50000", "a scene with inline tables nested 50,000 deep", 2,
         scene=_deep_toml(inline=True), expect=("nested too deeply",)),
    Case("set-value-nested-50000", "a --set value nested 50,000 deep", 2, command="render",
         argv=lambda d: _render(d, "render.background=" + "[" * 50_000 + "]" * 50_000),
         expect=("nested too deeply",), **NO_FILE),
    # --- --set paths through a number or a string
    Case("set-into-number", "--set skin.melanin.x=1 (melanin is a number)", 2, command="render",
         argv=lambda d: _render(d, "skin.melanin.x=1"), expect=("skin.melanin is a float",),
         place="--set", **NO_FILE),
    Case("set-into-string", "--set render.brdf.x=1 (brdf is a string)", 2, command="render",
         argv=lambda d: _render(d, "render.brdf.x=1"), expect=("render.brdf is a str",),
         place="--set", **NO_FILE),
    Case("set-into-number-deep", "--set skin.melanin.a.b.c=1", 2, command="render",
         argv=lambda d: _render(d, "skin.melanin.a.b.c=1"), expect=("not a table",),
         place="--set", **NO_FILE),
    Case("set-into-list-number", "--set render.light_dir.0.x=1 (an entry of a list of numbers)",
         2, command="render", argv=lambda d: _render(d, "render.light_dir.0.x=1"),
         expect=("render.light_dir.0 is a float",), place="--set", **NO_FILE),
    # --- camera and render values: overflow, the GL driver's limits
    Case("camera-distance-overflow", "--set render.distance=1e308 (the near/far planes overflow)",
         2, command="render", argv=lambda d: _render(d, "render.distance=1e308"),
         expect=("camera cannot be computed",), place="[render]", **NO_FILE),
    Case("camera-target-overflow", "--set render.target=[1e308, 0, 0]", 2, command="render",
         argv=lambda d: _render(d, "render.target=[1e308, 0.0, 0.0]"),
         expect=("overflow",), place="[render]", **NO_FILE),
    Case("samples-past-driver", "render.samples = 8 where the GL driver allows fewer", 2,
         command="render", setup=lambda mp: _driver_max_samples(mp, 4),
         argv=lambda d: _render(d, "render.samples=8"), expect=("allows at most 4",),
         place="render.samples", **NO_FILE),
    # --- OS errors, by errno, with the file
    Case("out-name-too-long", "--out with a 300-character folder name (ENAMETOOLONG)", 2,
         argv=lambda d: _map(d, d / LONG), expect=("too long", LONG[:50]), **NO_FILE),
    Case("mesh-name-too-long", "a scene naming a mesh file of 300 characters", 3,
         scene=scene_text(mesh=LONG + ".obj"), expect=("too long",), **NO_FILE),
    Case("out-under-a-file", "--out below a plain file (ENOTDIR)", 2,
         before=lambda d: (d / "plain").write_text("x"),
         argv=lambda d: _map(d, d / "plain" / "out"), expect=("plain",), **NO_FILE),
    Case("write-efbig", "a file-size limit reached while writing uv.npy (EFBIG)", 4,
         setup=_save_raises(lambda f: OSError(errno.EFBIG, "File too large", str(f))),
         expect=("larger than this process may write", "uv.npy"), **NO_FILE),
    Case("write-enospc-named", "the disk fills up while writing uv.npy (ENOSPC)", 4,
         setup=_save_raises(lambda f: OSError(errno.ENOSPC, "No space left on device",
                                              str(f))),
         expect=("disk is full", "uv.npy"), **NO_FILE),
    Case("write-enospc-unnamed", "the disk fills up; the error names no file: the line does", 4,
         setup=_save_raises(lambda f: OSError(errno.ENOSPC, "No space left on device")),
         expect=("disk is full", "uv.npy"), **NO_FILE),
    Case("write-erofs", "the output folder is on a read-only disk (EROFS)", 2,
         setup=_save_raises(lambda f: OSError(errno.EROFS, "Read-only file system", str(f))),
         expect=("read-only",), **NO_FILE),
    Case("write-eacces", "writing into the output folder is not permitted (EACCES)", 2,
         setup=_save_raises(lambda f: PermissionError(errno.EACCES, "Permission denied",
                                                      str(f))),
         expect=("cannot write (permission denied)",), **NO_FILE),
    Case("read-eacces-mesh", "the mesh cannot be read (EACCES): 'cannot read', not 'write'", 3,
         setup=_reading_denied("m.obj"), expect=("cannot read (permission denied)",)),
    Case("read-eacces-scene", "the scene file cannot be read (EACCES)", 2,
         setup=_reading_denied("s.toml"), expect=("cannot",)),
    Case("mesh-is-folder", "a folder given as the mesh", 3, mesh=None, before=_folder("m.obj"),
         expect=("this is a folder",)),
    Case("mesh-is-fifo", "a FIFO given as the mesh: named, not read (no hang)", 3, mesh=None,
         before=_fifo("m.obj"), expect=("named pipe (FIFO)",)),
    Case("mesh-is-dev-zero", "/dev/zero (through a link m.obj) given as the mesh", 3, mesh=None,
         before=_link_dev_zero("m.obj"), expect=("character device",)),
    Case("scene-is-folder", "a folder given as the scene", 2, scene="(none)",
         argv=lambda d: _map(d, scene="sub"), before=_folder("sub"),
         expect=("this is a folder", "scene file"), **NO_FILE),
    Case("scene-is-fifo", "a FIFO given as the scene: named, not read (no hang)", 2,
         scene="(none)", argv=lambda d: _map(d, scene="f.toml"), before=_fifo("f.toml"),
         expect=("named pipe (FIFO)",), **NO_FILE),
    Case("scene-is-dev-zero", "/dev/zero given as the scene", 2, scene="(none)",
         argv=lambda d: ["map", "/dev/zero", "--out", d / "out"],
         expect=("/dev/zero", "character device"), **NO_FILE),
    # --- --frames that cannot be allocated; memory
    Case("animate-frames-huge", "animate --frames 10^12", 2, command="animate", scene="hand",
         args=("--frames", "1000000000000"), expect=("out of range",), place="--frames",
         **NO_FILE),
    Case("export-frames-huge", "export --frames 10^12", 2, command="export", scene="hand",
         args=("--frames", "1000000000000"), expect=("out of range",), place="--frames",
         **NO_FILE),
    Case("view-frames-huge", "view --headless --frames 10^12", 2, command="view", scene="hand",
         args=("--headless", "--frames", "1000000000000"), expect=("out of range",),
         place="--frames", **NO_FILE),
    Case("out-of-memory", "an allocation fails (MemoryError, as under ulimit -v)", 4,
         setup=_save_raises(lambda f: MemoryError("Unable to allocate 7.28 TiB for an array "
                                                  "with shape (1000000000000,)")),
         expect=("out of memory", "7.28 TiB"), **NO_FILE),
    # --- finding 7: silently odd output
    Case("vmax-zero", "compare --vmax 0", 2, command="compare",
         argv=lambda d: ["compare", d / "m.obj", d / "m.obj", "--out", d / "out", "--vmax", "0"],
         expect=("positive",), place="--vmax", **NO_FILE),
    Case("vmax-negative", "compare --vmax -1", 2, command="compare",
         argv=lambda d: ["compare", d / "m.obj", d / "m.obj", "--out", d / "out",
                         "--vmax=-1"], expect=("positive",), place="--vmax", **NO_FILE),
    Case("vmax-nan", "compare --vmax nan", 2, command="compare",
         argv=lambda d: ["compare", d / "m.obj", d / "m.obj", "--out", d / "out", "--vmax", "nan"],
         expect=("positive",), place="--vmax", **NO_FILE),
    Case("vmax-inf", "compare --vmax inf", 2, command="compare",
         argv=lambda d: ["compare", d / "m.obj", d / "m.obj", "--out", d / "out", "--vmax", "inf"],
         expect=("positive",), place="--vmax", **NO_FILE),
    Case("mesh-1e-20-across", "a mesh 1e-20 mm across: refused (mm wrinkles are meaningless)", 3,
         mesh=lambda: _with(V=V0 * 1e-21), expect=("mm across", "meaningless"),
         place="part.unit"),
    Case("two-vectors-one-vertex", "two vectors of one field on one vertex: a warning names both",
         0, fields=SAME_VERTEX, expect=("vectors[0] and vectors[1] both land on vertex 27",)),
    Case("escape-in-file-name", "a mesh file name with a terminal escape sequence: escaped", 3,
         mesh=None, scene=scene_text(mesh="m\\u001b[31m.obj"),
         expect=("m\\x1b[31m.obj", "no such file"), **NO_FILE),
    Case("newline-in-file-name", "a mesh file name with a line break: still one line", 3,
         mesh=None, scene=scene_text(mesh="a\\nb.obj"), expect=("a\\nb.obj",), **NO_FILE),
]


def _driver_max_samples(monkeypatch, n: int) -> None:
    """setup: the GL context reports GL_MAX_SAMPLES = n (llvmpipe's is 4)."""
    from skinwrinkles.render.renderer import standalone_context
    try:
        ctx = standalone_context()
    except Exception:          # no GL here: the case cannot run
        import pytest
        pytest.skip("no OpenGL context")
    info = dict(ctx.info)
    info["GL_MAX_SAMPLES"] = min(n, int(info.get("GL_MAX_SAMPLES", n) or n))
    monkeypatch.setattr(type(ctx), "info", property(lambda self: info), raising=False)


# --- issue 12: mesh files read as they say (OBJ encodings and indices, part.select, glTF)
def _glb_json(doc: dict) -> bytes:
    """A GLB of one JSON chunk (no binary chunk)."""
    import json
    import struct
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<I4s", len(js), b"JSON") + js
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


_DRACO = {"asset": {"version": "2.0"}, "extensionsUsed": ["KHR_draco_mesh_compression"],
          "extensionsRequired": ["KHR_draco_mesh_compression"], "meshes": [], "nodes": []}

CASES += [
    Case("obj-vt-out-of-range", "an OBJ face naming texture coordinate 999 of 64", 3,
         mesh=lambda: GOOD_OBJ + "f 1/999 2/1 3/1\n",
         expect=("texture coordinate index 999 is out of range",),
         place=f"line {GOOD_OBJ.count(chr(10)) + 1}"),
    Case("obj-latin1-comment", "an OBJ with a latin-1 comment (not UTF-8): read", 0,
         mesh=lambda: "# modelé par Hélène\n".encode("latin-1") + GOOD_OBJ.encode()),
    Case("obj-bom", "an OBJ starting with a UTF-8 byte-order mark: read", 0,
         mesh=lambda: b"\xef\xbb\xbf" + GOOD_OBJ.encode()),
    Case("select-unknown", "part.select names a material the file does not have", 2,
         scene=scene_text().replace('mesh = "m.obj"', 'mesh = "m.obj"\nselect = ["material:Nope"]'),
         expect=("'material:Nope' is not in", "no named parts"), place="part.select[0]"),
    Case("gltf-draco", "a GLB that needs KHR_draco_mesh_compression", 3, mesh_name="m.glb",
         mesh=lambda: _glb_json(_DRACO), scene=scene_text(mesh="m.glb"),
         expect=("KHR_draco_mesh_compression", "without Draco"), place="extensionsRequired"),
]
