"""The catalogue's output-folder family (issue 16): planted manifests and journals, things
in the way, other commands' and the user's files, inputs, / and home, a held lock, a full
disk. Accepted states exit 0 with a warning and touch nothing outside ``--out``; refused
ones are one line with ``--out`` left as it was (the runner checks that)."""

from __future__ import annotations

import errno
import json
import os
import threading
from pathlib import Path

from test_bad_inputs import FIELDS, Case, run_cli, scene_text, vec, wrinkle

FAMILY = "Output folders"

MANIFEST = ".skinwrinkles-manifest.json"
JOURNAL = ".skinwrinkles-journal.json"


def _out(folder: Path) -> Path:
    out = folder / "out"
    out.mkdir(exist_ok=True)
    return out


def _victim(folder: Path) -> Path:
    (folder / "outside").mkdir(exist_ok=True)
    v = folder / "outside" / "victim.txt"
    v.write_text("the user's file")
    return v


def _manifest(make):
    """before(): a victim outside --out, then ``make(folder)`` as out/'s manifest."""
    def before(folder: Path) -> None:
        _victim(folder)
        data = make(folder)
        (_out(folder) / MANIFEST).write_text(data if isinstance(data, str) else json.dumps(data))
    return before


def _victim_kept(folder: Path) -> None:
    assert (folder / "outside" / "victim.txt").read_text() == "the user's file"


def _letters(folder: Path) -> None:
    _victim(folder)
    for ch in "uvnpy":
        (_out(folder) / ch).write_text(ch)
    (_out(folder) / MANIFEST).write_text(json.dumps({"map": "uv.npy"}))


def _letters_kept(folder: Path) -> None:
    for ch in "uvnpy":
        assert (folder / "out" / ch).read_text() == ch


def _sub_link(folder: Path) -> None:
    _victim(folder)
    (_out(folder) / "sub").symlink_to(folder / "outside", target_is_directory=True)
    (_out(folder) / MANIFEST).write_text(json.dumps({"map": ["sub/victim.txt"]}))


def _file_link(folder: Path) -> None:
    v = _victim(folder)
    (_out(folder) / "field_9.npy").symlink_to(v)
    (_out(folder) / MANIFEST).write_text(json.dumps({"map": ["field_9.npy"]}))


def _mine(folder: Path) -> None:
    (_out(folder) / "mine.txt").write_text("the user's")
    (_out(folder) / MANIFEST).write_text(json.dumps({"map": ["mine.txt"]}))


def _mine_kept(folder: Path) -> None:
    assert (folder / "out" / "mine.txt").read_text() == "the user's"


def _in_the_way(name: str, kind: str = "dir"):
    def before(folder: Path) -> None:
        out = _out(folder)
        if kind == "dir":
            (out / name).mkdir()
        elif kind == "link-dir":
            (folder / "elsewhere").mkdir()
            (out / name).symlink_to(folder / "elsewhere", target_is_directory=True)
        else:
            (out / name).write_text("the user's own " + name)
    return before


def _others(folder: Path) -> None:
    (_out(folder) / "uv.npy").write_text("fine's, say")
    (_out(folder) / MANIFEST).write_text(json.dumps({"fine": ["uv.npy"]}))


def _journal(folder: Path) -> None:
    _victim(folder)
    (_out(folder) / ".staging-1-x").mkdir()
    (_out(folder) / JOURNAL).write_text(json.dumps({
        "stage": ".staging-1-x", "command": "map", "moves": [],
        "remove": ["../outside/victim.txt"]}))


def _killed_commit(folder: Path) -> None:
    """A map run, then a second one killed after its journal: its uv.npy still staged."""
    code, _, err = run_cli(["map", str(folder / "s.toml"), "--out", str(folder / "out"),
                            "--no-pictures"])
    assert code == 0, err
    stage = folder / "out" / ".staging-999999-k"
    stage.mkdir()
    (stage / "uv.npy").write_bytes((folder / "out" / "uv.npy").read_bytes())
    (folder / "out" / JOURNAL).write_text(json.dumps({
        "stage": stage.name, "command": "map", "moves": ["uv.npy"], "remove": []}))


def _no_journal_left(folder: Path) -> None:
    assert not (folder / "out" / JOURNAL).exists()
    assert not list((folder / "out").glob(".staging-*"))


def _dead_stage(folder: Path) -> None:
    stage = _out(folder) / ".staging-999999-dead"
    stage.mkdir()
    (stage / "uv.npy").write_bytes(b"half")


_HELD: dict[str, threading.Event] = {}


def _hold_lock(folder: Path) -> None:
    import fcntl
    out = _out(folder)
    got, done = threading.Event(), threading.Event()
    _HELD[str(folder)] = done

    def hold() -> None:
        fd = os.open(out, os.O_RDONLY)
        fcntl.flock(fd, fcntl.LOCK_EX)
        got.set()
        done.wait(30)
        os.close(fd)
    threading.Thread(target=hold, daemon=True).start()
    got.wait(5)


def _release(folder: Path) -> None:
    _HELD.pop(str(folder)).set()


def _short_lock_wait(mp) -> None:
    import skinwrinkles.io.output as output
    mp.setattr(output, "LOCK_TIMEOUT_S", 0.2)


def _full_at_manifest(mp) -> None:
    import skinwrinkles.io.output as output
    real = output.save_json

    def full(path, obj):
        if Path(path).name == MANIFEST:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, obj)
    mp.setattr(output, "save_json", full)


def _earlier_map(folder: Path) -> None:
    (folder / "two.toml").write_text(scene_text())
    code, _, err = run_cli(["map", str(folder / "two.toml"), "--out", str(folder / "out"),
                            "--no-pictures"])
    assert code == 0, err


def _earlier_fine(folder: Path) -> None:
    code, _, err = run_cli(["fine", str(folder / "s.toml"), "--out", str(folder / "out"),
                            "--quiet"])
    assert code == 0, err


def _deep(folder: Path) -> str:
    return "[" * 100000 + "]" * 100000


def _map_into(where):
    return lambda folder: ["map", folder / "s.toml", "--out", where(folder), "--no-pictures"]


ONE_FIELD = '[[field]]\nname = "a"\n' + vec()

CASES = [
    # --- planted manifests: ignored, reported, nothing deleted (exit 0)
    Case("manifest-dotdot", "a planted manifest naming ../outside/victim.txt", 0,
         before=_manifest(lambda f: {"map": ["../outside/victim.txt"]}), check=_victim_kept,
         expect=("outside the folder",)),
    Case("manifest-absolute", "a planted manifest naming an absolute path", 0,
         before=_manifest(lambda f: {"map": [str(f / "outside" / "victim.txt")]}),
         check=_victim_kept, expect=("an absolute path",)),
    Case("manifest-string", "a manifest entry that is a string, not a list", 0,
         before=_letters, check=_letters_kept, expect=("not a list of files",)),
    Case("manifest-list", "a manifest that is [] instead of a table", 0,
         before=_manifest(lambda f: []), expect=("not a table of commands",)),
    Case("manifest-not-json", "a manifest that is not JSON", 0,
         before=_manifest(lambda f: "{not json"), expect=("cannot be read",)),
    Case("manifest-deep", "a manifest nested 100,000 deep", 0,
         before=_manifest(_deep), expect=("cannot be read",)),
    Case("manifest-symlinked-folder", "a manifest entry reached through a link to outside", 0,
         before=_sub_link, check=_victim_kept, expect=("sub/victim.txt",)),
    Case("manifest-symlink-file", "a manifest entry that is a link to a file outside", 0,
         before=_file_link, check=_victim_kept, expect=("symbolic link",)),
    Case("manifest-reserved", "a manifest naming itself, the journal, a staging folder", 0,
         before=_manifest(lambda f: {"map": [MANIFEST, JOURNAL, ".staging-1-x/uv.npy"]}),
         expect=("keeps for itself",)),
    Case("manifest-junk", "manifest entries that are numbers, null, tables, '', '.'", 0,
         before=_manifest(lambda f: {"map": [1, None, {"a": 1}, "", "."], "fine": 7}),
         expect=("not a file name",)),
    Case("manifest-nul", "a manifest entry with a NUL byte or a backslash", 0,
         before=_manifest(lambda f: {"map": ["uv\u0000.npy", "..\\victim.txt"]}),
         expect=("not a file name",)),
    Case("manifest-users-file", "a manifest giving the user's mine.txt to map", 0,
         before=_mine, check=_mine_kept, expect=("not a file 'map' writes",)),
    # --- journals
    Case("journal-planted", "a planted journal removing ../outside/victim.txt", 0,
         before=_journal, check=_victim_kept, expect=(JOURNAL, "ignored and removed")),
    Case("journal-killed-commit", "a commit killed after its journal: completed next run", 0,
         before=_killed_commit, check=_no_journal_left, expect=("completed the commit",)),
    Case("dead-staging-folder", "a staging folder of a killed run", 0, before=_dead_stage,
         check=lambda f: not list((f / "out").glob(".staging-*")) or (_ for _ in ()).throw(
             AssertionError("staging folder left"))),
    Case("rerun-fewer-fields", "map rerun with one field: its own stale field_2.npy goes", 0,
         before=_earlier_map, fields=ONE_FIELD, expect=("removed 1 file(s)", "field_2.npy"),
         check=lambda f: (f / "out" / "field_1.npy").is_file() or (_ for _ in ()).throw(
             AssertionError("field_1.npy"))),
    Case("out-is-the-scenes-folder", "--out the folder of the scene and mesh (no names shared)",
         0, argv=_map_into(lambda f: f), expect=()),
    # --- refused: one line, --out as it was
    Case("manifest-is-a-folder", "a folder named like the manifest", 2,
         before=_in_the_way(MANIFEST), expect=("is a folder",), names_file=None),
    Case("folder-in-the-way", "a folder named uv.npy where map writes a file", 2,
         before=_in_the_way("uv.npy"), expect=("uv.npy", "is a folder"), names_file=None),
    Case("link-to-folder-in-the-way", "a link to a folder named uv.npy", 2,
         before=_in_the_way("uv.npy", "link-dir"), expect=("uv.npy", "link to a folder"),
         names_file=None),
    Case("users-file", "the user's own uv.npy, which no map run wrote", 2,
         before=_in_the_way("uv.npy", "file"), expect=("no 'map' run wrote it",),
         names_file=None),
    Case("other-commands-file", "uv.npy listed as another command's", 2, before=_others,
         expect=("written by the 'fine' run",), names_file=None),
    Case("export-over-fine", "export into fine's folder (both write normal.png)", 2,
         command="export", args=("--quiet", "--size", "64"), before=_earlier_fine,
         expect=("written by the 'fine' run",), names_file=None),
    Case("input-overwrite", "large --out the mesh's folder, the mesh named wrinkled.obj", 2,
         command="large", mesh_name="wrinkled.obj", extra=wrinkle(),
         argv=lambda f: ["large", f / "s.toml", "--out", f, "--edits", "0"],
         expect=("an input of this command",), names_file=None),
    Case("out-root", "--out /", 2, argv=_map_into(lambda f: "/"),
         expect=("root or a home folder",), names_file=None),
    Case("out-home", "--out the home folder itself", 2, argv=_map_into(lambda f: Path.home()),
         expect=("root or a home folder",), names_file=None),
    Case("lock-held", "another run holds the folder's lock past the wait", 2,
         setup=_short_lock_wait, before=_hold_lock, check=_release,
         expect=("another run has been writing",), names_file=None),
    Case("disk-full-at-manifest", "the disk fills up exactly at the manifest write", 4,
         setup=_full_at_manifest, expect=("No space left on device",), names_file=None),
]
