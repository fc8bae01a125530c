"""Nothing lost (issue 8): interrupted runs leave the output folder as it was.

* ``skinwrinkles fine`` stopped by SIGTERM or SIGINT (Ctrl-C) while it carves,
  over a folder holding an earlier complete run: exit 130, the folder
  byte-identical to before, no staging folder or partial file left.
* A signal that arrives while :class:`~skinwrinkles.io.output.OutputDir` moves the
  finished files into place is held until the move is done: the folder then
  holds only the new, complete files, never a mixture.
* A rerun that writes fewer files removes the earlier run's extra ones and says so.
* A staging folder left by a run killed outright (SIGKILL) is cleared by the next run.
* A full disk while staging: one line, exit 4, the folder untouched.
* Two runs committing into one folder at once: one run's files or the other's, not both.
* (slow) Ctrl-C to ``render``'s process group stops it and its MP4 encoder: exit 130.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from skinwrinkles.core.errors import EXIT_INTERRUPTED
from skinwrinkles.io.output import MANIFEST, OutputDir, save_json, save_png16

EXE = str(Path(sys.executable).with_name("skinwrinkles"))


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (hidden ones too) -> sha256 of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def earlier_run(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """A folder holding a complete ``fine hand --size 256`` run."""
    out = tmp_path_factory.mktemp("earlier") / "fine"
    p = subprocess.run([EXE, "fine", "hand", "--size", "256", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    snap = snapshot(out)
    assert "height.png" in snap and MANIFEST in snap
    return out, snap


def _interrupt_while_carving(out: Path, sig: int) -> tuple[int, str]:
    """Start ``fine hand --size 4096`` into ``out``, send ``sig`` once it is carving."""
    p = subprocess.Popen([EXE, "fine", "hand", "--size", "4096", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = threading.Event()
    err: list[str] = []

    def read() -> None:   # the progress bar says "carving" once the handlers are in place
        buf = ""
        while True:
            ch = p.stderr.read(1)
            if not ch:
                break
            buf += ch
            if "carving" in buf:
                seen.set()
        err.append(buf)

    t = threading.Thread(target=read, daemon=True)
    t.start()
    assert seen.wait(90), "the run never started carving"
    time.sleep(0.2)
    assert p.poll() is None, "the run finished before it could be interrupted"
    p.send_signal(sig)
    code = p.wait(timeout=60)
    t.join(10)
    p.stdout.close()
    return code, "".join(err)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_interrupted_fine_leaves_folder_as_it_was(earlier_run, sig):
    out, before = earlier_run
    code, err = _interrupt_while_carving(out, sig)
    assert code == EXIT_INTERRUPTED, err[-2000:]
    assert "interrupted" in err and "Traceback" not in err, err[-2000:]
    assert snapshot(out) == before                        # byte-identical, nothing added
    assert not list(out.glob(".staging-*")) and not list(out.rglob("*.part*"))


def test_interrupted_first_run_leaves_no_folder(tmp_path):
    out = tmp_path / "new"
    code, err = _interrupt_while_carving(out, signal.SIGTERM)
    assert code == EXIT_INTERRUPTED, err[-2000:]
    assert not out.exists()


def _fake_run(root: Path, names: list[str], value: float, command: str = "fine") -> OutputDir:
    with OutputDir(root, command) as out:
        for n in names:
            save_png16(out.path(n), np.full((8, 8), value))
    return out


def test_signal_during_commit_is_held_until_the_files_are_in_place(tmp_path, monkeypatch):
    """SIGINT sent while the files are being moved: all new files land, then it is raised."""
    # Python's own Ctrl-C handler, whatever an earlier test (a Dask cluster, the CLI) left
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _signal_during_commit(tmp_path, monkeypatch)
    finally:
        signal.signal(signal.SIGINT, previous)


def _signal_during_commit(tmp_path, monkeypatch):
    root = tmp_path / "o"
    names = [f"f{i}.png" for i in range(6)]
    _fake_run(root, names, 0.25)
    old = snapshot(root)
    real_replace = os.replace
    calls = []

    def replace_and_interrupt(a, b):
        if Path(b).parent == root and Path(b).name in names:   # moving into place
            if not calls:
                os.kill(os.getpid(), signal.SIGINT)   # Ctrl-C as the first file moves
            calls.append(b)
        real_replace(a, b)

    import skinwrinkles.io.output as output
    monkeypatch.setattr(output.os, "replace", replace_and_interrupt)
    with pytest.raises(KeyboardInterrupt):
        _fake_run(root, names, 0.75)
        time.sleep(1.0)                               # where an unheld signal would land late
    monkeypatch.undo()
    new = snapshot(root)
    changed = [n for n in names if new[n] != old[n]]
    assert len(calls) == len(names)                   # the signal came during the move
    assert changed == names                           # every file from the new run, none old
    assert not list(root.glob(".staging-*"))


def test_rerun_removes_and_lists_the_earlier_runs_extra_files(tmp_path, caplog):
    # the removal is logged as a warning (the command line shows it as 'skinwrinkles: warning:')
    caplog.set_level("WARNING", logger="skinwrinkles")
    root = tmp_path / "o"
    _fake_run(root, ["a.png", "b.png", "c.png"], 0.5)
    (root / "mine.txt").write_text("the user's own file")
    _fake_run(root, ["x.png"], 0.5, command="map")     # another command's files stay
    out = _fake_run(root, ["a.png"], 0.5)
    assert out.removed == ["b.png", "c.png"]
    assert any("removed 2 file(s)" in r.getMessage() and r.levelname == "WARNING"
               for r in caplog.records)
    assert sorted(p.name for p in root.iterdir()) == sorted(
        [MANIFEST, "a.png", "mine.txt", "x.png"])


def test_killed_runs_staging_folder_is_cleared(tmp_path):
    root = tmp_path / "o"
    _fake_run(root, ["a.png"], 0.5)
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()                                          # a pid that no longer runs
    dead = root / f".staging-{p.pid}-abc"
    dead.mkdir()
    (dead / "half.png").write_bytes(b"\x89PNG half")
    alive = root / f".staging-{os.getpid()}-xyz"      # a live run's folder is left alone
    alive.mkdir()
    _fake_run(root, ["a.png"], 0.5)
    assert not dead.exists() and alive.exists()


def test_failed_write_leaves_no_partial_file(tmp_path):
    dest = tmp_path / "r.json"
    save_json(dest, {"a": 1})

    class Boom:
        pass
    with pytest.raises(TypeError):
        save_json(dest, {"a": Boom()})
    assert dest.read_text().strip().endswith("}") and '"a": 1' in dest.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_full_disk_leaves_folder_as_it_was(earlier_run, monkeypatch, capsys):
    """ENOSPC while the files are staged: one line, exit 4, the folder untouched."""
    import errno

    from skinwrinkles.cli import main
    out, before = earlier_run

    def full(path, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr(np, "save", full)
    code = main(["map", "hand", "--out", str(out), "--no-pictures"])
    err = capsys.readouterr().err
    assert code == 4, err
    assert "No space left on device" in err and "Traceback" not in err
    assert snapshot(out) == before


def test_concurrent_runs_into_one_folder_never_mix(tmp_path, monkeypatch):
    """Two runs committing into one folder at once: it ends all one run's or the other's."""
    import skinwrinkles.io.output as output
    root = tmp_path / "o"
    names = [f"f{i}.png" for i in range(20)]
    _fake_run(root, names, 0.5)
    real_replace = os.replace

    def slow_replace(a, b):          # one run's disk is slower: the two commits overlap
        real_replace(a, b)
        if Path(b).parent == root:   # moving into place, not staging
            time.sleep(0.01 if threading.current_thread().name == "slow" else 0.001)
    monkeypatch.setattr(output.os, "replace", slow_replace)
    runs = [threading.Thread(target=_fake_run, args=(root, names, v), name=name)
            for v, name in ((0.25, "slow"), (0.75, "fast"))]
    for t in runs:
        t.start()
    for t in runs:
        t.join(60)
    monkeypatch.undo()
    snap = snapshot(root)
    assert len({snap[n] for n in names}) == 1, "the folder mixes the two runs' files"


@pytest.mark.slow
def test_ctrl_c_in_a_terminal_stops_render_and_its_encoder(tmp_path):
    """Ctrl-C reaches the whole process group (the MP4 encoder too): exit 130, nothing left."""
    out = tmp_path / "render"
    p = subprocess.Popen([EXE, "render", "hand", "--out", str(out), "--frames", "96",
                          "--size", "128"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    kids: list[str] = []
    t0 = time.time()
    while time.time() - t0 < 120 and p.poll() is None and not kids:   # the encoder is up
        time.sleep(0.2)
        kids = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True,
                              text=True).stdout.split()
    assert kids and p.poll() is None, "render finished before it could be interrupted"
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == EXIT_INTERRUPTED, err[-2000:]
    assert "Traceback" not in err
    assert not out.exists()
    for k in kids:                                    # no encoder left running
        assert not Path(f"/proc/{k}").exists() or "zombie" in Path(f"/proc/{k}/status").read_text()
