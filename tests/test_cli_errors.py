"""The command line's one top-level handler (issue 16, findings 5 and 7).

Unit tests of :func:`skinwrinkles.core.errors.user_error` /
:func:`~skinwrinkles.core.errors.from_os_error` (errno -> exit code and line),
:func:`~skinwrinkles.core.errors.escape_controls`, :func:`skinwrinkles.cli.report`
and :func:`skinwrinkles.cli.numba_cache_fallback`; then, in child processes,
the errors only a real limit gives: ``ulimit -f`` (EFBIG), ``ulimit -v``
(RLIMIT_AS), no EGL vendor, and the warnings that stay off stderr without
``--verbose`` (a RuntimeWarning, a C library writing to descriptor 2).
The catalogue rows of the same families are in ``tests/cases_errors.py``.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from skinwrinkles import cli
from skinwrinkles.core.errors import (MeshError, SceneError, escape_controls, from_os_error,
                                      user_error)
from test_bad_inputs import run_cli

EXE = str(Path(sys.executable).with_name("skinwrinkles"))
SRC = str(Path(__file__).resolve().parents[1] / "src")


def _one_line(err: str, command: str) -> str:
    lines = [l for l in err.splitlines() if l.strip()]
    assert lines, err
    assert "Traceback" not in err, err[-3000:]
    assert sum(": error:" in l for l in lines) == 1, err[-3000:]
    assert lines[-1].startswith(f"skinwrinkles {command}: error: "), err[-3000:]
    assert "(fix: " in lines[-1] and lines[-1].endswith(")"), lines[-1]
    return lines[-1]


def _child(args: list[str], env: dict | None = None, preexec=None, timeout: float = 300):
    e = {**os.environ, "PYTHONPATH": SRC, **(env or {})}
    return subprocess.run([EXE, *args], capture_output=True, text=True, env=e,
                          preexec_fn=preexec, timeout=timeout)


# ----------------------------------------------------------------------------- escaping

@pytest.mark.parametrize("raw, shown", [
    ("plain name", "plain name"),
    ("red\x1b[31mname", "red\\x1b[31mname"),
    ("two\nlines", "two\\nlines"),
    ("bell\x07", "bell\\x07"),
    ("abc\u202edcba", "abc\\u202edcba"),          # a bidirectional override
    ("caf\u00e9 \u4e2d", "caf\u00e9 \u4e2d"),          # printable non-ASCII stays
])
def test_escape_controls(raw, shown):
    assert escape_controls(raw) == shown


def test_stdout_keeps_newlines_and_tabs():
    assert escape_controls("a\tb\nc\x1b", keep="\n\t") == "a\tb\nc\\x1b"


def test_scene_name_with_escapes_reaches_stdout_escaped(tmp_path):
    from test_bad_inputs import GOOD_OBJ, scene_text
    (tmp_path / "m.obj").write_text(GOOD_OBJ)
    (tmp_path / "s.toml").write_text(
        scene_text().replace('name = "t"', 'name = "t\\u001b]0;pwned\\u0007\\u001b[2J"'))
    code, out, err = run_cli(["map", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                              "--no-pictures"])
    assert code == 0, err
    assert "\x1b" not in out and "\x07" not in out and "\x1b" not in err
    assert "t\\x1b]0;pwned\\x07\\x1b[2J" in out


# ----------------------------------------------------------------------------- errno table

@pytest.mark.parametrize("en, reading, code, words", [
    (errno.ENOENT, True, 3, "no such file"),
    (errno.EACCES, True, 3, "cannot read (permission denied)"),
    (errno.EACCES, False, 2, "cannot write (permission denied)"),
    (errno.EPERM, False, 2, "cannot write (permission denied)"),
    (errno.ENOSPC, None, 4, "disk is full"),
    (errno.EDQUOT, None, 4, "disk is full"),
    (errno.EFBIG, None, 4, "larger than this process may write"),
    (errno.EROFS, None, 2, "read-only"),
    (errno.ENAMETOOLONG, False, 2, "too long"),
    (errno.ENAMETOOLONG, True, 3, "too long"),
    (errno.EISDIR, True, 3, "folder, where a file is expected"),
    (errno.ENOTDIR, False, 2, "is a file, not a folder"),
    (errno.ELOOP, True, 3, "symbolic links"),
    (errno.EMFILE, None, 4, "too many open files"),
    (errno.ENOMEM, None, 4, "out of memory"),
    (errno.EPIPE, False, 4, "broken pipe"),
    (errno.EIO, True, 3, "cannot read"),
    (errno.EIO, False, 4, "cannot write"),
])
def test_os_errors_map_to_codes(en, reading, code, words):
    e = OSError(en, os.strerror(en), "/some/file.png")
    got = from_os_error(e, reading=reading)
    assert got.exit_code == code, got.line()
    assert words in got.line() and got.line().startswith("/some/file.png: ")
    assert got.fix


def test_write_only_errnos_are_never_called_reading():
    # a full disk while "reading" is a bug in the caller's guess: it is a write
    got = from_os_error(OSError(errno.ENOSPC, "No space left on device", "/x"), reading=True)
    assert got.exit_code == 4 and "cannot write" in got.line()


def test_an_error_without_a_file_is_named_by_the_file_being_written(tmp_path):
    target = tmp_path / "frame_0001.png"

    def write(path):
        with open(path, "wb") as fh:
            raise OSError(errno.ENOSPC, "No space left on device")   # as fh.write() says it
    with pytest.raises(OSError) as info:
        write(target)
    got = from_os_error(info.value)
    assert str(target) in got.line() and got.exit_code == 4


def test_the_output_folder_is_named_when_nothing_else_is():
    got = from_os_error(OSError(errno.ENOSPC, "No space left on device"), out="/data/out")
    assert got.line().startswith("/data/out: ")


def test_a_staged_file_is_named_by_its_final_name():
    e = OSError(errno.ENOSPC, "No space left on device", "/d/out/.staging-12-ab/frames/f.png")
    got = from_os_error(e, out="/d/out")
    assert got.line().startswith("/d/out/frames/f.png: ")


def test_reading_and_writing_are_told_apart_by_the_traceback(tmp_path):
    f = tmp_path / "in.obj"
    f.write_text("v 0 0 0\n")

    def load_mesh(path):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    def save_png(path):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))
    for fn, verb, code in ((load_mesh, "cannot read", 3), (save_png, "cannot write", 2)):
        with pytest.raises(OSError) as info:
            fn(f)
        got = user_error(info.value)
        assert verb in got.line() and got.exit_code == code, got.line()


# ----------------------------------------------------------------------------- other families

def test_recursion_in_a_scene_names_the_line(tmp_path):
    import tomllib
    text = "[scene]\nname = 'a'\n\n[render]\nx = " + "[" * 50_000 + "]" * 50_000 + "\n"
    with pytest.raises(RecursionError) as info:
        tomllib.loads(text)
    got = user_error(info.value, scene=str(tmp_path / "s.toml"))
    assert got.exit_code == 2 and "nested too deeply" in got.line()
    assert got.line().startswith(f"{tmp_path / 's.toml'}: line 5: ")


def test_recursion_elsewhere_is_bad_input_data():
    def down(n):
        return down(n + 1)
    with pytest.raises(RecursionError) as info:
        down(0)
    got = user_error(info.value, inputs=("/m/deep.glb",))
    assert got.exit_code == 3 and got.line().startswith("/m/deep.glb: ")


def test_memory_error_is_exit_4():
    got = user_error(MemoryError("Unable to allocate 8 GiB"), scene="/s.toml")
    assert got.exit_code == 4 and "out of memory (Unable to allocate 8 GiB)" in got.line()


def test_gl_errors_and_a_missing_driver():
    Error = type("Error", (Exception,), {"__module__": "_moderngl"})
    got = user_error(Error("the number of samples is invalid"), scene="/s.toml")
    assert got.exit_code == 4 and "OpenGL driver refused" in got.line()
    got = user_error(Error("requested device index 0, but found 0 devices"))
    assert got.exit_code == 4 and "no usable OpenGL driver" in got.line()


def test_numba_cannot_cache_is_one_line():
    got = user_error(RuntimeError("cannot cache function '_rand': no locator available "
                                  "for file '/ro/furrows.py'"))
    assert got.exit_code == 4 and "NUMBA_CACHE_DIR" in got.fix


def test_bugs_stay_bugs():
    assert user_error(ZeroDivisionError("x")) is None
    assert user_error(KeyError("k")) is None
    assert cli.report(TypeError("t"), "map") is None


def test_user_errors_pass_through():
    e = MeshError("bad", file="m.obj")
    assert user_error(e) is e
    code, line = cli.report(SceneError("bad key", file="s.toml", place="fine.size"), "fine")
    assert code == 2 and line == "skinwrinkles fine: error: s.toml: fine.size: bad key"


def test_a_bug_prints_its_traceback_and_exit_1(monkeypatch):
    import skinwrinkles.commands.parts as parts

    def boom():
        raise ZeroDivisionError("a bug")
    monkeypatch.setattr(parts, "_rows", boom)
    code, _, err = run_cli(["parts"])
    assert code == 1 and "Traceback" in err and "ZeroDivisionError" in err


# ----------------------------------------------------------------------------- numba's cache

def test_numba_cache_falls_back_to_a_temporary_folder(monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(cli, "_writable", lambda folder: False)   # nothing is writable
    folder = cli.numba_cache_fallback()
    assert folder is not None and os.environ["NUMBA_CACHE_DIR"] == folder
    assert folder.startswith(__import__("tempfile").gettempdir())


def test_numba_cache_left_alone_when_writable(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    assert cli.numba_cache_fallback() is None
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "cache")


def test_an_unwritable_numba_cache_dir_is_replaced(monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/proc/skinwrinkles-no-such-folder/cache")
    folder = cli.numba_cache_fallback()
    assert folder is not None and os.environ["NUMBA_CACHE_DIR"] == folder


def test_unwritable_home_and_cache_dir_still_run(tmp_path):
    """HOME and NUMBA_CACHE_DIR nowhere writable: the command runs (exit 0)."""
    p = _child(["map", "hand", "--out", str(tmp_path / "o"), "--no-pictures"],
               env={"HOME": "/proc/skinwrinkles-no-home",
                    "NUMBA_CACHE_DIR": "/proc/skinwrinkles-no-such-folder"})
    assert p.returncode == 0, p.stderr[-2000:]
    assert "Traceback" not in p.stderr


# ----------------------------------------------------------------------------- real limits

def _fsize(limit: int):
    def pre():
        import resource
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


def test_file_size_limit_is_one_line(tmp_path):
    """``ulimit -f``: writing past it is EFBIG (Python ignores SIGXFSZ): exit 4, the file."""
    p = _child(["fine", "hand", "--size", "256", "--out", str(tmp_path / "o"), "--quiet"],
               preexec=_fsize(20_000))
    assert p.returncode == 4, p.stderr[-3000:]
    line = _one_line(p.stderr, "fine")
    # the file named: a height image, or numba's cache file when its cache is cold
    assert "file-size limit 20000 bytes" in line and (".png" in line or ".nbc" in line), line
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").glob("*.png"))


def test_address_space_limit_is_one_line(tmp_path):
    """``ulimit -v`` 2.5 GiB and requests that need more: exit 4 in one line.

    ``fine --size 12000`` is refused up front by its estimate; ``animate --size
    6000`` runs into the limit part-way (numpy's MemoryError), named with it.
    """
    def pre():
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (2_500 * 2**20, 2_500 * 2**20))
    for cmd in (["fine", "hand", "--size", "12000"],
                ["animate", "hand", "--frames", "3", "--size", "6000"]):
        p = _child([*cmd, "--out", str(tmp_path / cmd[0]), "--quiet"], preexec=pre)
        assert p.returncode == 4, p.stderr[-3000:]
        line = _one_line(p.stderr, cmd[0])
        assert "would need" in line or "out of memory" in line, line
        assert not (tmp_path / cmd[0]).exists()


@pytest.mark.parametrize("command", [
    ["render", "hand", "--frames", "1", "--size", "16", "--texture-size", "16", "--no-video"],
    ["view", "hand", "--headless", "--frames", "1", "--size", "16", "--texture-size", "16"],
])
def test_no_egl_vendor_is_one_line(tmp_path, command):
    """No EGL vendor library (glvnd finds none): exit 4, one line, no traceback."""
    p = _child([*command, "--out", str(tmp_path / "o")],
               env={"__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json"),
                    "DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert p.returncode == 4, p.stderr[-3000:]
    line = _one_line(p.stderr, command[0])
    assert "OpenGL" in line, line


# ----------------------------------------------------------------------------- quiet stderr

NOISY = """
import os, sys, warnings
import numpy as np
import skinwrinkles.commands.parts as parts
rows = parts._rows
def noisy():
    os.write(2, b"libEGL warning: NATIVE NOISE\\n")
    warnings.warn("stray warning", RuntimeWarning)
    np.float64(1.0) / np.float64(0.0)
    return rows()
parts._rows = noisy
from skinwrinkles.cli import main
raise SystemExit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("verbose", [False, True])
def test_third_party_noise_only_with_verbose(verbose):
    p = subprocess.run([sys.executable, "-c", NOISY, "parts", *(["--verbose"] if verbose else [])],
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": SRC},
                       timeout=120)
    assert p.returncode == 0, p.stderr
    for s in ("NATIVE NOISE", "stray warning", "divide by zero"):
        assert (s in p.stderr) == verbose, (s, p.stderr)
    assert "Bundled body parts" in p.stdout


def test_library_warnings_stay_without_verbose(tmp_path):
    from test_bad_inputs import GOOD_OBJ, scene_text
    (tmp_path / "m.obj").write_text(GOOD_OBJ)
    (tmp_path / "s.toml").write_text(scene_text().replace('mesh = "m.obj"',
                                                          'mesh = "m.obj"\nunit = "m"'))
    p = _child(["map", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--no-pictures"])
    assert p.returncode == 0, p.stderr
    assert "skinwrinkles: warning:" in p.stderr and "is part.unit" in p.stderr


def test_the_error_line_is_last_after_a_progress_bar(tmp_path):
    p = _child(["render", "hand", "--frames", "1", "--size", "16", "--texture-size", "16",
                "--no-video", "--out", str(tmp_path / "o"), "--set", "render.distance=1e308"])
    assert p.returncode in (2, 4), p.stderr[-2000:]
    _one_line(p.stderr, "render")


# ----------------------------------------------------------------------------- identical runs

RUNS = {
    "map": ["map", "hand", "--no-pictures"],
    "fine": ["fine", "hand", "--size", "64", "--quiet"],
    "large": ["large", "hand", "--edits", "2"],
    "animate": ["animate", "hand", "--frames", "2", "--size", "32", "--quiet"],
    "export": ["export", "hand", "--size", "32", "--frames", "1", "--quiet"],
    "render": ["render", "hand", "--frames", "2", "--size", "32", "--texture-size", "32",
               "--no-video"],
    "view": ["view", "hand", "--headless", "--frames", "2", "--size", "32", "--texture-size",
             "32"],
}
VARIES = {"view": {"ui.png"}}     # the panels show this run's frame rate


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.mark.parametrize("command", list(RUNS))
def test_identical_runs_differ_only_in_timings(tmp_path, command):
    """Two runs of one command: every file byte-identical except each JSON's "timings"."""
    import json
    if command in ("render", "view"):
        try:
            from skinwrinkles.render.renderer import standalone_context
            standalone_context()
        except Exception:
            pytest.skip("no OpenGL context")
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        code, _, err = run_cli([*RUNS[command], "--out", str(out)])
        assert code == 0, err[-2000:]
        runs.append(_files(out))
    assert runs[0].keys() == runs[1].keys()
    jsons = 0
    for name, data in runs[0].items():
        other = runs[1][name]
        if name.endswith(".json") and not name.startswith("."):
            a, b = json.loads(data), json.loads(other)
            assert "timings" in a, name                      # every record has its timings
            a.pop("timings"), b.pop("timings")
            assert a == b, name
            jsons += 1
        elif name not in VARIES.get(command, ()):
            assert data == other, name
    assert jsons >= 1
