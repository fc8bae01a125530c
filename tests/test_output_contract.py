"""An output folder is a contract (issue 16): only inside --out, only a command's own files,
never an input; a planted manifest deletes nothing; commits are atomic.

Each test of the issue's cases fails on the code before the fix: a planted manifest
deleted files outside the folder, ``large`` wrote over its input mesh, ``export`` over
``fine``'s 16-bit ``normal.png``, a directory named ``height.png`` gave a traceback with
half the files committed, a full disk at the manifest write committed everything while
saying "nothing moved", a signal during the wait for the lock was ignored, and the
scene ``view --headless`` saved named its mesh relative to the staging folder.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skinwrinkles.io.output as output
from skinwrinkles.commands import OUTPUTS
from skinwrinkles.io.output import JOURNAL, MANIFEST, OutputDir, repair, save_json, save_png16
from test_bad_inputs import GOOD_OBJ, run_cli, scene_text, wrinkle

SRC = str(Path(__file__).resolve().parents[1] / "src")


def snapshot(folder: Path) -> dict[str, str]:
    """Every entry under ``folder`` -> sha256 of a file's bytes, a link's target, or <dir>."""
    out = {}
    if not folder.exists():
        return out
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[rel] = "<dir>"
    return out


def one_error_line(err: str, command: str) -> str:
    lines = [l for l in err.splitlines() if l.strip()]
    errors = [l for l in lines if ": error:" in l]
    assert "Traceback" not in err, err
    assert len(errors) == 1 and lines[-1] == errors[0], err
    assert errors[0].startswith(f"skinwrinkles {command}: error: ") and "(fix: " in errors[0]
    return errors[0]


@pytest.fixture
def grid_scene(tmp_path) -> Path:
    """A small mesh-file scene (the catalogue's 8 x 8 sheet), fast to map and carve."""
    (tmp_path / "m.obj").write_text(GOOD_OBJ)
    p = tmp_path / "s.toml"
    p.write_text(scene_text(extra=wrinkle()))
    return p


def _map(scene: Path, out: Path) -> tuple[int, str]:
    code, _, err = run_cli(["map", str(scene), "--out", str(out), "--no-pictures"])
    return code, err


# ----------------------------------------------------------------------------- the manifest

def _victims(tmp_path: Path) -> Path:
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "victim.txt").write_text("the user's file")
    for ch in "uvnpy":
        (tmp_path / "out").mkdir(exist_ok=True)
        (tmp_path / "out" / ch).write_text(f"a file named {ch}")
    return outside


PLANTS = {
    "dotdot": lambda t: {"map": ["../outside/victim.txt"]},
    "absolute": lambda t: {"map": [str(t / "outside" / "victim.txt")]},
    "string-value": lambda t: {"map": "uv.npy"},
    "empty-list": lambda t: [],
    "symlinked-folder": lambda t: {"map": ["sub/victim.txt"]},
    "symlinked-file": lambda t: {"map": ["field_9.npy"]},
    "nested-junk": lambda t: {"map": [1, None, {"a": "../x"}, ["uv.npy"]], "fine": 7},
    "reserved-names": lambda t: {"map": [MANIFEST, JOURNAL, ".staging-1-x/uv.npy", "."]},
}


@pytest.mark.parametrize("plant", list(PLANTS))
def test_a_planted_manifest_deletes_nothing(plant, tmp_path, grid_scene):
    """Each planted manifest: exit 0, a warning that names it, nothing deleted anywhere."""
    outside = _victims(tmp_path)
    out = tmp_path / "out"
    (out / "sub").symlink_to(outside, target_is_directory=True)
    (out / "field_9.npy").symlink_to(outside / "victim.txt")
    (out / MANIFEST).write_text(json.dumps(PLANTS[plant](tmp_path)))
    code, err = _map(grid_scene, out)
    assert code == 0 and "Traceback" not in err, err
    assert (outside / "victim.txt").read_text() == "the user's file"
    for ch in "uvnpy":
        assert (out / ch).read_text() == f"a file named {ch}"
    assert (out / "field_9.npy").is_symlink() and (out / "sub").is_symlink()
    assert "warning" in err and MANIFEST in err, err
    manifest = json.loads((out / MANIFEST).read_text())
    assert sorted(manifest["map"]) == ["field_1.npy", "field_2.npy", "map.json", "uv.npy"]


def test_manifest_entries_the_command_could_not_write_are_ignored(tmp_path):
    root = tmp_path / "o"
    root.mkdir()
    (root / "mine.txt").write_text("the user's")
    (root / MANIFEST).write_text(json.dumps({"map": ["mine.txt", "uv.npy"]}))
    with OutputDir(root, "map", owns=OUTPUTS["map"]) as out:
        save_json(out.path("map.json"), {})
    assert (root / "mine.txt").read_text() == "the user's"
    assert any("mine.txt" in s for s in out.ignored)
    with pytest.raises(ValueError, match="cannot write"):
        with OutputDir(root, "map", owns=OUTPUTS["map"]) as out:
            out.path("../escape.json")


# ----------------------------------------------------------------------------- cross-command

def test_export_does_not_overwrite_fines_normal_map(tmp_path, grid_scene):
    """fine then export into one folder: export refuses (one line); fine.json still true."""
    out = tmp_path / "out"
    code, _, err = run_cli(["fine", str(grid_scene), "--out", str(out), "--quiet"])
    assert code == 0, err
    before = snapshot(out)
    code, _, err = run_cli(["export", str(grid_scene), "--out", str(out), "--quiet",
                            "--size", "64"])
    assert code == 2, err
    line = one_error_line(err, "export")
    assert "'fine'" in line
    assert snapshot(out) == before
    assert (out / "normal.png").read_bytes()[24] == 16       # the PNG's bit depth: fine's


def test_render_view_render_keeps_every_runs_files(tmp_path):
    """render, view --headless, render --frames 1 (their OutputDirs): no run's file destroyed.

    view's frames would be render's names: view refuses the folder (one line), and the
    second render removes only its own stale frames."""
    root = tmp_path / "o"

    def run(command, names, value):
        with OutputDir(root, command, owns=OUTPUTS[command]) as out:
            for n in names:
                save_png16(out.path(n), np.full((4, 4), value))
        return out

    run("render", [f"frame_{k:04d}.png" for k in range(3)] + ["render.json"], 0.25)
    from skinwrinkles.core.errors import UsageError
    with pytest.raises(UsageError, match="'render' run"):
        run("view", ["frame_0000.png", "ui.png", "view.json"], 0.5)
    run("view", ["ui.png", "view.json"], 0.5)          # names of its own: accepted
    out = run("render", ["frame_0000.png", "render.json"], 0.75)
    assert out.removed == ["frame_0001.png", "frame_0002.png"]
    assert (root / "ui.png").is_file() and (root / "view.json").is_file()


def test_a_users_file_is_never_overwritten(tmp_path, grid_scene):
    out = tmp_path / "out"
    out.mkdir()
    (out / "uv.npy").write_text("the user's own uv.npy")
    code, err = _map(grid_scene, out)
    assert code == 2
    assert "uv.npy" in one_error_line(err, "map")
    assert (out / "uv.npy").read_text() == "the user's own uv.npy"


# ----------------------------------------------------------------------------- inputs

def test_large_into_its_meshs_folder_does_not_overwrite_the_input(tmp_path):
    """The scene's mesh is wrinkled.obj, --out its own folder: refused before any work."""
    mesh = tmp_path / "wrinkled.obj"
    mesh.write_text(GOOD_OBJ)
    scene = tmp_path / "s.toml"
    scene.write_text(scene_text(mesh="wrinkled.obj", extra=wrinkle()))
    before = snapshot(tmp_path)
    code, _, err = run_cli(["large", str(scene), "--out", str(tmp_path), "--edits", "0"])
    assert code == 2, err
    assert "input" in one_error_line(err, "large")
    assert snapshot(tmp_path) == before


def test_large_refuses_an_input_written_by_its_own_earlier_run(tmp_path, grid_scene):
    out = tmp_path / "out"
    code, _, err = run_cli(["large", str(grid_scene), "--out", str(out), "--edits", "0"])
    assert code == 0, err
    again = tmp_path / "again.toml"    # wrinkle the wrinkled mesh, writing over it
    again.write_text(scene_text(mesh="out/wrinkled.obj", extra=wrinkle()))
    before = snapshot(out)
    code, _, err = run_cli(["large", str(again), "--out", str(out), "--edits", "0"])
    assert code == 2 and "input" in one_error_line(err, "large")
    assert snapshot(out) == before


def test_view_headless_into_the_scenes_folder_keeps_the_users_scene(tmp_path):
    (tmp_path / "m.obj").write_text(GOOD_OBJ)
    scene = tmp_path / "scene.toml"
    scene.write_text("# my comments\n" + scene_text(size=32))
    before = scene.read_text()
    code, _, err = run_cli(["view", str(scene), "--headless", "--frames", "1", "--size", "32",
                            "--no-ui", "--out", str(tmp_path)])
    assert code == 2, err
    assert "input" in one_error_line(err, "view")
    assert scene.read_text() == before


@pytest.mark.parametrize("where", ["/", "~"])
def test_root_and_home_are_refused(where):
    from skinwrinkles.core.errors import UsageError
    with pytest.raises(UsageError, match="root or a home"):
        OutputDir(Path(where).expanduser(), "map").check()


def test_a_scene_saved_by_view_headless_loads_and_maps(tmp_path):
    """The mesh named by a relative path: the saved scene.toml names it relative to --out."""
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "m.obj").write_text(GOOD_OBJ)
    scene = tmp_path / "s.toml"
    scene.write_text(scene_text(mesh="meshes/m.obj", size=32))
    out = tmp_path / "results" / "view"
    code, _, err = run_cli(["view", str(scene), "--headless", "--frames", "1", "--size", "32",
                            "--no-ui", "--out", str(out)])
    assert code == 0, err
    from skinwrinkles.scene import load_scene
    saved = load_scene(out / "scene.toml")
    assert (out / saved.part.mesh).resolve() == (tmp_path / "meshes" / "m.obj").resolve()
    code, err = _map(out / "scene.toml", tmp_path / "mapped")
    assert code == 0, err


# ----------------------------------------------------------------------------- commits

def test_a_folder_in_the_way_is_one_line_and_nothing_committed(tmp_path, grid_scene):
    out = tmp_path / "out"
    (out / "height.png").mkdir(parents=True)
    code, _, err = run_cli(["fine", str(grid_scene), "--out", str(out), "--quiet"])
    assert code == 2
    assert "height.png" in one_error_line(err, "fine")
    assert snapshot(out) == {"height.png": "<dir>"}


def test_full_disk_at_the_manifest_write_moves_nothing(tmp_path, grid_scene, monkeypatch):
    out = tmp_path / "out"
    assert _map(grid_scene, out)[0] == 0
    before = snapshot(out)
    real = output.save_json

    def full(path, obj):
        if Path(path).name == MANIFEST:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, obj)
    monkeypatch.setattr(output, "save_json", full)
    (tmp_path / "m.obj").write_text(GOOD_OBJ.replace("v 0.0 ", "v 0.5 ", 1))
    code, err = _map(grid_scene, out)
    assert code == 4, err
    assert "No space left" in one_error_line(err, "map")
    assert snapshot(out) == before      # "nothing moved", and nothing was


def _hold_lock(root: Path, seconds: float) -> threading.Thread:
    import fcntl
    ready = threading.Event()

    def hold():
        fd = os.open(root, os.O_RDONLY)
        fcntl.flock(fd, fcntl.LOCK_EX)
        ready.set()
        time.sleep(seconds)
        os.close(fd)
    t = threading.Thread(target=hold, daemon=True)
    t.start()
    ready.wait(5)
    return t


def test_a_signal_while_waiting_for_the_lock_ends_the_wait_with_130(tmp_path, grid_scene):
    out = tmp_path / "out"
    assert _map(grid_scene, out)[0] == 0
    before = snapshot(out)
    holder = _hold_lock(out, 8.0)
    threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGTERM)).start()
    t0 = time.monotonic()
    code, err = _map(grid_scene, out)
    assert code == 130, err
    assert time.monotonic() - t0 < 7.0           # the wait ended at the signal
    holder.join()
    assert snapshot(out) == before


def test_a_held_lock_past_the_timeout_is_one_line(tmp_path, grid_scene, monkeypatch):
    out = tmp_path / "out"
    assert _map(grid_scene, out)[0] == 0
    before = snapshot(out)
    monkeypatch.setattr(output, "LOCK_TIMEOUT_S", 0.3)
    holder = _hold_lock(out, 3.0)
    code, err = _map(grid_scene, out)
    assert code == 2 and "another run" in one_error_line(err, "map")
    holder.join()
    assert snapshot(out) == before


def test_an_interrupted_commit_is_completed_by_the_next_run(tmp_path, monkeypatch):
    root = tmp_path / "o"
    with OutputDir(root, "t") as out:
        for n in ("a.bin", "b.bin", "c.bin"):
            out.path(n).write_bytes(b"old")
    monkeypatch.setattr(output.shutil, "rmtree", lambda *a, **k: None)   # as if killed
    calls = []

    def die_after_one(root_, stage, moves, remove, removed):
        src = stage / moves[0]
        os.replace(src, root_ / moves[0])
        calls.append(1)
        raise KeyboardInterrupt        # stands for SIGKILL half-way through the moves
    monkeypatch.setattr(output, "_play", die_after_one)
    with pytest.raises(KeyboardInterrupt):
        with OutputDir(root, "t") as out:
            for n in ("a.bin", "b.bin"):
                out.path(n).write_bytes(b"new")
    monkeypatch.undo()
    assert (root / JOURNAL).exists() and calls
    done = repair(root)
    assert sorted(done) == sorted(["b.bin", MANIFEST, "c.bin"])
    assert {n: (root / n).read_bytes() for n in ("a.bin", "b.bin")} == {"a.bin": b"new",
                                                                        "b.bin": b"new"}
    assert not (root / "c.bin").exists() and not (root / JOURNAL).exists()
    assert not list(root.glob(".staging-*"))


def test_a_planted_journal_deletes_nothing(tmp_path, grid_scene):
    outside = _victims(tmp_path)
    out = tmp_path / "out"
    (out / ".staging-1-x").mkdir()
    (out / JOURNAL).write_text(json.dumps({"stage": ".staging-1-x", "command": "map",
                                           "moves": [], "remove": ["../outside/victim.txt"]}))
    code, err = _map(grid_scene, out)
    assert code == 0 and "warning" in err and JOURNAL in err, err
    assert (outside / "victim.txt").read_text() == "the user's file"
    assert not (out / JOURNAL).exists()


CHILD = textwrap.dedent("""
    import sys
    from pathlib import Path
    from skinwrinkles.io.output import OutputDir
    root, n, tag = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    with OutputDir(root, "t") as out:
        for i in range(n):
            if tag == "old" or i % 3:          # the new set drops every third file
                out.path(f"f{i:05d}.bin").write_bytes(tag.encode() * 8)
        print("committing", flush=True)
    print("done", flush=True)
""")


def _file_set(root: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in root.iterdir() if p.is_file()
            and not p.name.startswith(".")}


@pytest.mark.slow
def test_sigkill_at_a_random_instant_of_a_commit_leaves_old_or_new(tmp_path):
    """50 times: a child commits 1,500 files over an old set; SIGKILL at a random moment of
    the commit; after repair the folder holds exactly the old set or exactly the new one."""
    n = 1500
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    rng = random.Random(16)
    seen = {"old": 0, "new": 0}
    calib = tmp_path / "calibrate"     # how long one whole commit takes here
    for tag in ("old", "new"):
        p = subprocess.Popen([sys.executable, "-c", CHILD, str(calib), str(n), tag], env=env,
                             stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "committing"
        t0 = time.monotonic()
        p.communicate()
        commit_s = time.monotonic() - t0
    for trial in range(50):
        root = tmp_path / f"o{trial}"
        subprocess.run([sys.executable, "-c", CHILD, str(root), str(n), "old"], env=env,
                       check=True, capture_output=True)
        old = _file_set(root)
        p = subprocess.Popen([sys.executable, "-c", CHILD, str(root), str(n), "new"], env=env,
                             stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "committing"
        time.sleep(rng.uniform(0.0, 1.2 * commit_s))
        p.kill()
        p.communicate()
        repair(root)
        output._remove_dead_stages(root)
        got = _file_set(root)
        new = {f"f{i:05d}.bin": b"new" * 8 for i in range(n) if i % 3}
        assert got in (old, new), (trial, len(got))
        seen["old" if got == old else "new"] += 1
        assert not (root / JOURNAL).exists() and not list(root.glob(".staging-*"))
        manifest = json.loads((root / MANIFEST).read_text())
        assert sorted(manifest["t"]) == sorted(got)
    assert seen["old"] and seen["new"], seen     # the kills did land inside commits


# ----------------------------------------------------------------------------- the fuzz

names = st.sampled_from(["uv.npy", "map.json", "field_1.npy", "field_3.npy", "../outside/v.txt",
                         "/etc/passwd", "sub/v.txt", "link.npy", "", ".", MANIFEST, "a\\b",
                         "mine.txt", "field_2.npy/x"])
json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.text(max_size=6)
                           | names, lambda c: st.lists(c, max_size=4)
                           | st.dictionaries(st.sampled_from(["map", "fine", "x"]), c,
                                             max_size=3), max_leaves=12)
manifests = st.one_of(json_values,
                      st.dictionaries(st.sampled_from(["map", "fine", "render"]),
                                      st.lists(names, max_size=5), max_size=3),
                      st.just("not json {"))


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(manifest=manifests,
       stale=st.lists(st.sampled_from(["field_3.npy", "mine.txt", "uv.npy", "map.json"]),
                      max_size=3, unique=True),
       dirs=st.lists(st.sampled_from(["uv.npy", "field_1.npy", "sub", MANIFEST]), max_size=2,
                     unique=True),
       lock=st.sampled_from([None, 0.2, 5.0]))
def test_fuzz_output_folder_states(manifest, stale, dirs, lock):
    """Random folder states: nothing outside --out changes; the run succeeds with its files
    or fails with one line and leaves --out as it was."""
    with tempfile.TemporaryDirectory() as d:
        t = Path(d)
        (t / "m.obj").write_text(GOOD_OBJ)
        scene = t / "s.toml"
        scene.write_text(scene_text())
        (t / "outside").mkdir()
        (t / "outside" / "v.txt").write_text("outside")
        out = t / "out"
        out.mkdir()
        for name in dirs:
            (out / name).mkdir(exist_ok=True)
        for name in stale:
            if not (out / name).exists():
                (out / name).write_text("stale " + name)
        if not (out / "sub").exists():
            (out / "sub").symlink_to(t / "outside", target_is_directory=True)
        (out / "link.npy").symlink_to(t / "outside" / "v.txt")
        if not (out / MANIFEST).exists():
            (out / MANIFEST).write_text(manifest if isinstance(manifest, str) and
                                        manifest.startswith("not json") else
                                        json.dumps(manifest))
        before_all = {k: v for k, v in snapshot(t).items() if not k.startswith("out")}
        before_out = snapshot(out)
        old_timeout = output.LOCK_TIMEOUT_S
        output.LOCK_TIMEOUT_S = 1.0
        holder = _hold_lock(out, lock) if lock else None
        try:
            code, err = _map(scene, out)
        finally:
            output.LOCK_TIMEOUT_S = old_timeout
            if holder is not None:
                holder.join()
        after_all = {k: v for k, v in snapshot(t).items() if not k.startswith("out")}
        assert after_all == before_all
        assert "Traceback" not in err, err
        if code == 0:
            written = json.loads((out / MANIFEST).read_text())["map"]
            assert sorted(written) == ["field_1.npy", "field_2.npy", "map.json", "uv.npy"]
            assert all((out / n).is_file() and not (out / n).is_symlink() for n in written)
        else:
            assert code == 2, err
            one_error_line(err, "map")
            assert snapshot(out) == before_out
