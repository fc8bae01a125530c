"""The tasks of ``skinwrinkles batch``: one output of one job, or a chunk of its frames.

A task is a plain table (see :func:`skinwrinkles.commands.batch.plan`), so that
it pickles to a Dask worker unchanged; :func:`run_task` runs it there (or in
the batch's own process with ``--workers 0``) through the existing commands
and the session API:

* ``map``, ``fine``: the command's own ``run`` with parsed arguments;
* ``export``: :func:`skinwrinkles.export.exporter.export_scene` (as the
  ``export`` command does, with the job's preset);
* ``animate`` frames ``first`` to ``stop - 1``: the ``animate`` command's
  per-frame loop over :func:`skinwrinkles.session.build_animation`
  (``frame_NNNN.obj``, ``height_NNNN.png``);
* ``render`` frames ``first`` to ``stop - 1``:
  :func:`skinwrinkles.session.render_scene` at those frames' times
  (``frame_NNNN.png``).

Every task writes through :class:`~skinwrinkles.io.output.OutputDir` (one
transaction), then a **stamp**, ``batch-<output>[-<first>-<last>].json`` in
the same folder and also through an OutputDir: the task's table and the
sha256 of each file it wrote (of a JSON record, its content less its
timings: :func:`content_sha256`). A task is complete when its stamp is in the
folder's verified manifest, holds the same table and every file still has
its hash; :func:`run_task` then skips it. A worker killed part-way leaves no
stamp (and a staging folder the next run clears): the task is redone.

A worker process keeps the last :data:`SESSIONS_KEPT` sessions it prepared for
``animate`` and ``render`` (keyed by the scene file, the hashes of its inputs,
the preset and the texture size), so the next chunks of a job skip the
preparation (refinement, large wrinkles, rig, carving).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import logging
import time
import traceback
from pathlib import Path
from typing import Any

__all__ = ["run_task", "task_complete", "stamp_name", "file_sha256", "content_sha256",
           "forget_sessions", "TASK_OUTPUTS", "SESSIONS_KEPT"]

TASK_OUTPUTS = ("map", "fine", "animate", "render", "export")
"""The outputs a job can ask for, in the order its tasks are planned."""

# the keys of a task that say what it makes (its stamp keeps them; a change redoes it)
_SPEC_KEYS = ("id", "job", "output", "folder", "scene", "scene_sha256", "preset", "size",
              "frames", "first", "stop", "render_size", "format", "exr")


def stamp_name(task: dict) -> str:
    """The file name of a task's stamp in its folder.

    Parameters
    ----------
    task : dict
        A planned task (``output``, and ``first`` and ``stop`` for a chunk of frames).

    Returns
    -------
    str
        ``batch-fine.json``, ``batch-render-0000-0007.json`` (frames 0 to 7), ...
    """
    return f"batch-{_slug(task)}.json"


def _slug(task: dict) -> str:
    if task.get("stop") is None:
        return task["output"]
    return f"{task['output']}-{task['first']:04d}-{task['stop'] - 1:04d}"


def _work_key(task: dict) -> str:
    """A chunk's command key in the folder's manifest (``animate 0000-0007``)."""
    return f"{task['output']} {task['first']:04d}-{task['stop'] - 1:04d}"


def _stamp_key(task: dict) -> str:
    """The stamp's command key in the folder's manifest."""
    return f"batch {_slug(task)}"


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file's bytes, read in blocks.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def content_sha256(path: str | Path) -> str:
    """The sha256 of what a file says: its bytes, a JSON record's without its timings.

    A command's JSON record keeps its run's timings under ``"timings"``
    (:func:`skinwrinkles.commands.timings_apart`); two runs differ only there,
    so a stamp hashes the rest (the keys sorted, as ``save_json`` writes them).

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    path = Path(path)
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError):
            data = None
        if isinstance(data, dict):
            data.pop("timings", None)
            text = json.dumps(data, indent=2, sort_keys=True) + "\n"
            return hashlib.sha256(text.encode()).hexdigest()
    return file_sha256(path)


def _spec(task: dict) -> dict:
    return {k: task.get(k) for k in _SPEC_KEYS}


def task_complete(task: dict, out_root: str | Path) -> list[str] | None:
    """The files of a task that a run completed and nothing changed since, or None.

    Parameters
    ----------
    task : dict
        A planned task.
    out_root : str or Path
        The batch's output folder.

    Returns
    -------
    list of str or None
        The names (relative to the task's folder, its stamp last) when the
        stamp is in the folder's verified manifest, was written for the same
        task table, and every file it lists is a regular file with the hash it
        gives; otherwise None (the task must run).
    """
    from skinwrinkles.io.output import JOURNAL, read_manifest
    folder = Path(out_root) / task["folder"]
    name = stamp_name(task)
    if not folder.is_dir() or (folder / JOURNAL).exists():
        return None
    entries, _ = read_manifest(folder)
    if name not in entries.get(_stamp_key(task), []):
        return None
    try:
        data = json.loads((folder / name).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("task") != _spec(task) \
            or not isinstance(data.get("files"), dict):
        return None
    written = {n for ns in entries.values() for n in ns}
    for f, sha in data["files"].items():
        p = folder / f
        if f not in written or p.is_symlink() or not p.is_file():
            return None
        try:
            if content_sha256(p) != sha:
                return None
        except OSError:
            return None
    return sorted(data["files"]) + [name]


def _worker() -> str:
    try:
        from distributed import get_worker
        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


class _Messages(logging.Handler):
    """The library's warnings during a task, kept for the batch's summary."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.lines.append(record.getMessage())
        except Exception:  # (a logging handler must never raise)
            self.handleError(record)


def run_task(task: dict, out_root: str) -> dict:
    """Run one task of a batch, or skip it when a run already completed it.

    Parameters
    ----------
    task : dict
        A planned task (:func:`skinwrinkles.commands.batch.plan`).
    out_root : str
        The batch's output folder (absolute, as the workers see it).

    Returns
    -------
    dict
        ``id``; ``status`` (``"done"`` or ``"failed"``); ``ran`` (False: it was
        complete already); ``files`` (names relative to ``out_root``, sorted);
        ``error`` (one line), ``code`` (its exit code) and, for a bug,
        ``traceback``; ``seconds`` (wall), ``cpu_seconds`` (of the worker's
        process, all its threads), ``worker``, and ``stdout`` and ``messages``
        (what the command printed and logged).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    out = {"id": task["id"], "worker": _worker(), "status": "done", "ran": False,
           "files": [], "error": None, "code": 0, "stdout": "", "messages": []}
    folder = Path(out_root) / task["folder"]
    done = task_complete(task, out_root)
    if done is None:
        out["ran"] = True
        log = logging.getLogger("skinwrinkles")
        handler = _Messages()
        log.addHandler(handler)
        buf = io.StringIO()
        try:
            with contextlib.redirect_stdout(buf):
                names = _RUNNERS[task["output"]](task, folder)
                done = _write_stamp(task, folder, names)
        except Exception as e:
            from skinwrinkles.core.errors import escape_controls, user_error
            err = user_error(e, scene=task.get("scene"), out=str(folder))
            if err is None:
                out.update(code=1, error=f"{type(e).__name__}: {e}",
                           traceback=traceback.format_exc())
            else:
                out.update(code=err.exit_code, error=escape_controls(err.line()))
            out["status"] = "failed"
            done = []
        finally:
            log.removeHandler(handler)
        out["stdout"] = buf.getvalue()
        out["messages"] = handler.lines
    out["files"] = sorted(f"{task['folder']}/{n}" for n in done)
    out["seconds"] = time.perf_counter() - t0
    out["cpu_seconds"] = time.process_time() - c0
    return out


def _write_stamp(task: dict, folder: Path, names: list[str]) -> list[str]:
    """Hash the task's files and write its stamp (its own transaction); all its names."""
    from skinwrinkles.io.output import OutputDir, save_json
    files = {n: content_sha256(folder / n) for n in sorted(names)}
    name = stamp_name(task)
    with OutputDir(folder, _stamp_key(task), owns=(name,)) as out:
        save_json(out.path(name), {"task": _spec(task), "files": files})
    return sorted(files) + [name]


def _scene(task: dict):
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session import with_preset
    return with_preset(load_scene(task["scene"]), task.get("preset") or None)


_SESSIONS: dict[tuple, Any] = {}
SESSIONS_KEPT = 2
"""Prepared sessions a worker process keeps for the next chunks of the same job."""


def _session(task: dict):
    """The job's prepared Session, built once per worker process (for its next chunks).

    Keyed by everything it is made of (the scene file, the hashes of its inputs, the
    preset, the texture size); the per-frame update keeps no state between frames, so
    a chunk gives the same bytes on a fresh session or a reused one.
    """
    from skinwrinkles.session import build_animation
    key = (task["scene"], json.dumps(task["scene_sha256"], sort_keys=True),
           task.get("preset") or "", task["size"] or 0)
    s = _SESSIONS.pop(key, None)
    if s is None:
        s = build_animation(_scene(task), size=task["size"] or None, carve=True)
    _SESSIONS[key] = s                      # the most recently used last
    while len(_SESSIONS) > SESSIONS_KEPT:
        del _SESSIONS[next(iter(_SESSIONS))]
    return s


def forget_sessions() -> None:
    """Drop the sessions this process keeps for the next chunks of a job.

    Returns
    -------
    None
    """
    _SESSIONS.clear()


def _manifest_files(folder: Path, command: str) -> list[str]:
    from skinwrinkles.io.output import read_manifest
    return list(read_manifest(folder)[0].get(command, []))


def _run_map(task: dict, folder: Path) -> list[str]:
    from skinwrinkles.commands import map as map_command
    map_command.run(argparse.Namespace(scene=task["scene"], out=str(folder), no_pictures=False))
    return _manifest_files(folder, "map")


def _run_fine(task: dict, folder: Path) -> list[str]:
    from skinwrinkles.commands import fine
    fine.run(argparse.Namespace(scene=task["scene"], out=str(folder), size=task["size"] or None,
                                seed=None, exr=bool(task.get("exr")), quiet=True))
    return _manifest_files(folder, "fine")


def _run_export(task: dict, folder: Path) -> list[str]:
    from skinwrinkles.commands import OUTPUTS, scene_inputs, timings_apart
    from skinwrinkles.export.exporter import export_scene
    from skinwrinkles.io.output import OutputDir, save_json
    scene = _scene(task)
    with OutputDir(folder, "export", owns=OUTPUTS["export"],
                   inputs=scene_inputs(scene)) as out:
        rep = export_scene(scene, out.path, fmt=task["format"], frames=task["frames"],
                           size=task["size"] or None, unit="m", animate_maps=True)
        save_json(out.path("export.json"), timings_apart(
            {**rep.info, "files": rep.files + ["export.json"]}, "seconds"))
    return list(out.written)


def _chunk_names(task: dict, patterns: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(p.format(i) for i in range(task["first"], task["stop"]) for p in patterns)


def _run_animate(task: dict, folder: Path) -> list[str]:
    """The ``animate`` command's per-frame loop, for frames ``first`` to ``stop - 1``."""
    from skinwrinkles.commands import scene_inputs
    from skinwrinkles.io.meshes import save_mesh
    from skinwrinkles.io.output import OutputDir, save_png16
    anim = _session(task)
    scene = anim.scene
    times = anim.times(task["frames"])
    hm = anim.height_modulator()
    owns = _chunk_names(task, ("frame_{:04d}.obj", "height_{:04d}.png"))
    with OutputDir(folder, _work_key(task), owns=owns,
                   inputs=scene_inputs(scene)) as out:
        for i in range(task["first"], task["stop"]):
            st = anim.updater.update(anim.deformed(float(times[i])))
            save_mesh(out.path(f"frame_{i:04d}.obj"), st.V, anim.F, anim.UV, st.N)
            if hm is not None:
                save_png16(out.path(f"height_{i:04d}.png"), hm(st.s_fine, anim.r_fine))
    return list(out.written)


def _run_render(task: dict, folder: Path) -> list[str]:
    """``render_scene`` at the times of frames ``first`` to ``stop - 1`` (PNG frames)."""
    from skinwrinkles.commands import scene_inputs
    from skinwrinkles.io.output import OutputDir, save_png8
    from skinwrinkles.session import render_scene
    model = _session(task)
    scene = model.scene
    size = task["size"] or None
    first = task["first"]
    times = model.times(task["frames"])[first:task["stop"]]
    owns = _chunk_names(task, ("frame_{:04d}.png",))
    with OutputDir(folder, _work_key(task), owns=owns,
                   inputs=scene_inputs(scene)) as out:
        render_scene(scene, size=task["render_size"] or None, texture_size=size, times=times,
                     model=model, keep_images=False,
                     on_frame=lambda k, img: save_png8(out.path(f"frame_{first + k:04d}.png"),
                                                       img))
    return list(out.written)


_RUNNERS: dict[str, Any] = {"map": _run_map, "fine": _run_fine, "export": _run_export,
                            "animate": _run_animate, "render": _run_render}
