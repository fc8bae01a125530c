"""``skinwrinkles batch JOBS.toml``: many scenes, shots and outputs as Dask tasks.

A jobs file (TOML, see docs/guide.md, "Batches") lists jobs: a scene, an
optional animation preset and frame count, and the outputs to make of it
(``map``, ``fine``, ``animate``, ``render``, ``export``). :func:`plan` splits
each job into tasks, one per output, and for ``animate`` and ``render`` one per
chunk of ``frames_per_task`` frames; :func:`run` runs them on a
``distributed.LocalCluster`` of ``--workers`` processes (one thread each), on
an existing cluster (``--scheduler ADDRESS``), or one after the other in this
process (``--workers 0``). The outputs are the same bytes whichever way.

Each task writes its folder, ``OUT/<job>/<output>/``, as one transaction and
then a stamp of what it wrote (:mod:`skinwrinkles.commands.batch_tasks`), so a
rerun skips the tasks that are complete and redoes those a failure or a killed
worker left. ``OUT/batch.json`` lists every task's outputs, status and error;
its time and worker are kept apart under ``"timings"``. Tasks that fail are
reported one line each; the batch goes on with the others and exits with the
highest of their exit codes (4 for a task whose worker died).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import re
import sys
import time
import tomllib
import uuid
from dataclasses import dataclass
from pathlib import Path

from skinwrinkles.commands.batch_tasks import TASK_OUTPUTS, file_sha256, run_task
from skinwrinkles.core.errors import SceneError, SkinwrinklesError, UsageError
from skinwrinkles.core.params import document_fields, from_mapping, param

__all__ = ["add_arguments", "run", "BatchSpec", "JobSpec", "Jobs", "load_jobs", "plan",
           "BatchError"]

log = logging.getLogger(__name__)


@document_fields
@dataclass
class BatchSpec:
    """The ``[batch]`` table of a jobs file."""

    out: str = param("", doc="output folder, relative to the jobs file (default: "
                             "batch-<jobs file name> beside it); --out overrides it")
    frames_per_task: int = param(8, lo=1, hi=100000,
                                 doc="frames of an animate or render output done by one task")


@document_fields
@dataclass
class JobSpec:
    """One ``[[job]]`` of a jobs file: a scene and the outputs to make of it."""

    name: str = dataclasses.field(metadata={"doc": "the job's folder in the output folder "
                                            "(letters, digits, '.', '-', '_'); unique"})
    scene: str = dataclasses.field(metadata={"doc": "a bundled scene's name, or a scene file "
                                             "relative to the jobs file"})
    outputs: list[str] = param(["fine"], doc="what to make: any of map, fine, animate, "
                                             "render, export")
    preset: str = param("", doc="animation preset for animate, render and export (fist, "
                                "smile, ...; empty: the scene's own)")
    frames: int = param(0, lo=0, hi=100000, doc="frames of animate, render and export "
                                                "(0: the scene's animation.frames)")
    size: int = param(0, lo=0, hi=8192, doc="texture side in texels of fine, animate, render "
                                            "and export, 16 to 8192 (0: the scene's fine.size)")
    render_size: int = param(0, lo=0, hi=4096, doc="rendered image side in pixels, 16 to 4096 "
                                                   "(0: the scene's render.size)")
    format: str = param("gltf", choices=("gltf", "obj"), doc="file format of export")
    exr: bool = param(False, doc="fine also writes 32-bit float EXR files")


@dataclass
class Jobs:
    """A validated jobs file.

    Parameters
    ----------
    batch : BatchSpec
        The ``[batch]`` table.
    jobs : list of JobSpec
        The ``[[job]]`` tables, in order.
    scenes : list of Path
        Each job's scene file, resolved.
    path : Path
        The jobs file.
    """

    batch: BatchSpec
    jobs: list
    scenes: list
    path: Path


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*\Z")
_SECTIONS = {"batch": BatchSpec, "job": JobSpec}


class BatchError(SkinwrinklesError):
    """Some tasks of a batch failed; the exit code is the highest of theirs.

    Parameters
    ----------
    problem : str
        Which tasks failed.
    code : int
        The exit code.
    **where
        ``file``, ``place`` and ``fix``, as for every
        :class:`~skinwrinkles.core.errors.SkinwrinklesError`.
    """

    def __init__(self, problem: str, code: int, **where) -> None:
        self.exit_code = int(code)
        super().__init__(problem, **where)


def load_jobs(path: str | os.PathLike) -> Jobs:
    """Read and validate a jobs file, and every scene it names.

    Parameters
    ----------
    path : str or path-like
        The jobs file (TOML).

    Returns
    -------
    Jobs
        Every table checked, missing keys at their defaults.

    Raises
    ------
    SceneError
        A missing or malformed file, an unknown table or key, a wrong type, a
        value out of range, a repeated job name, an unknown output or preset;
        the message names the file, the key and the fix. Errors in a job's
        scene file name that file.
    """
    from skinwrinkles.core.errors import check_regular_file
    from skinwrinkles.scene import load_scene, resolve_scene_path, scene_names
    from skinwrinkles.session import with_preset
    path = Path(path)
    check_regular_file(path, SceneError, "jobs file", fix="check the path of the jobs file")
    file = str(path)
    try:
        table = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"not valid TOML ({e})", file=file,
                         fix="correct the syntax at the line given") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"cannot be read ({e})", file=file,
                         fix="check that it is a text TOML file") from None
    for key in table:
        if key not in _SECTIONS:
            import difflib
            close = difflib.get_close_matches(key, list(_SECTIONS), n=1)
            hint = f"did you mean [{close[0]}]?" if close else "known tables: [batch], [[job]]"
            raise SceneError(f"unknown table '{key}'", file=file, place=key,
                             fix=f"remove it or correct its spelling ({hint})")
    raw = table.get("batch", {})
    if not isinstance(raw, dict):
        raise SceneError("'batch' must be a table", file=file, place="batch",
                         fix="write it as [batch] followed by key = value lines")
    batch = from_mapping(BatchSpec, raw, where="batch", file=file)
    raw_jobs = table.get("job", [])
    if not isinstance(raw_jobs, list) or not all(isinstance(t, dict) for t in raw_jobs):
        raise SceneError("'job' must be an array of tables", file=file, place="job",
                         fix="write each job as [[job]] followed by key = value lines")
    if not raw_jobs:
        raise SceneError("no jobs", file=file, place="job",
                         fix='add a [[job]] with name = "...", scene = "hand" and outputs')
    jobs, scenes, seen = [], [], {}
    for i, t in enumerate(raw_jobs):
        where = f"job[{i}]"
        job = from_mapping(JobSpec, t, where=where, file=file)
        if not _NAME.match(job.name) or len(job.name) > 100:
            raise SceneError(f"name {job.name!r} cannot be a folder name", file=file,
                             place=f"{where}.name",
                             fix="use letters, digits, '.', '-' and '_' (not first)")
        if job.name in seen:
            raise SceneError(f"name '{job.name}' is also the name of job[{seen[job.name]}]",
                             file=file, place=f"{where}.name", fix="give each job its own name")
        seen[job.name] = i
        if not job.outputs:
            raise SceneError("no outputs", file=file, place=f"{where}.outputs",
                             fix=f"list some of {', '.join(TASK_OUTPUTS)}")
        for k, o in enumerate(job.outputs):
            if o not in TASK_OUTPUTS:
                raise SceneError(f"{o!r} is not an output", file=file,
                                 place=f"{where}.outputs[{k}]",
                                 fix=f"use any of {', '.join(TASK_OUTPUTS)}")
        if len(set(job.outputs)) != len(job.outputs):
            raise SceneError("an output is listed twice", file=file, place=f"{where}.outputs",
                             fix="list each output once")
        for key, lo, hi in (("size", 16, 8192), ("render_size", 16, 4096)):
            v = getattr(job, key)
            if v and not lo <= v <= hi:
                raise SceneError(f"{v} is out of range [{lo}, {hi}]", file=file,
                                 place=f"{where}.{key}",
                                 fix=f"give {lo} to {hi}, or 0 for the scene's own")
        given = Path(job.scene)
        bundled = given.suffix == "" and given.parent == Path(".") and \
            job.scene in scene_names()
        scene_path = resolve_scene_path(job.scene) if bundled or given.is_absolute() else \
            resolve_scene_path(path.parent / given) if job.scene else None
        if scene_path is None:
            raise SceneError("no scene", file=file, place=f"{where}.scene",
                             fix="give a bundled scene's name (hand, face, ...) or a .toml "
                                 "path relative to the jobs file")
        scene = load_scene(scene_path)
        try:
            with_preset(scene, job.preset or None)
        except UsageError as e:
            raise SceneError(e.problem, file=file, place=f"{where}.preset", fix=e.fix) from None
        jobs.append(job)
        scenes.append(scene_path.resolve())
    return Jobs(batch=batch, jobs=jobs, scenes=scenes, path=path.resolve())


def plan(jobs: Jobs) -> list[dict]:
    """Split the jobs into tasks: one per output, ``animate`` and ``render`` in chunks.

    Parameters
    ----------
    jobs : Jobs
        A validated jobs file (:func:`load_jobs`).

    Returns
    -------
    list of dict
        Plain tables (they pickle to a worker as they are): ``id``
        (``job/output`` or ``job/output[first-last]``), ``job``, ``output``,
        ``folder`` (relative to the output folder), ``scene`` (the scene
        file), ``scene_sha256`` (of it and its input files), ``preset``,
        ``size``, ``frames`` (of the whole sequence), ``first`` and ``stop``
        (the chunk's frames; None for a whole output), ``render_size``,
        ``format``, ``exr``.
    """
    from skinwrinkles.commands import scene_inputs
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session import with_preset
    tasks = []
    per = jobs.batch.frames_per_task
    for job, scene_path in zip(jobs.jobs, jobs.scenes):
        scene = with_preset(load_scene(scene_path), job.preset or None)
        animated = getattr(scene.animation, "kind", "none") not in ("none", "", None)
        n = job.frames or (scene.animation.frames if animated else 1)
        sha = {p.name: file_sha256(p) for p in scene_inputs(scene)}
        base = {"job": job.name, "scene": str(scene_path), "scene_sha256": sha,
                "preset": job.preset, "size": job.size, "frames": n,
                "render_size": job.render_size, "format": job.format, "exr": job.exr}
        for output in TASK_OUTPUTS:
            if output not in job.outputs:
                continue
            folder = f"{job.name}/{output}"
            if output in ("animate", "render"):
                for a in range(0, n, per):
                    b = min(a + per, n)
                    tasks.append({**base, "id": f"{folder}[{a:04d}-{b - 1:04d}]",
                                  "output": output, "folder": folder, "first": a, "stop": b})
            else:
                tasks.append({**base, "id": folder, "output": output, "folder": folder,
                              "first": None, "stop": None})
    return tasks


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles batch`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("jobs", metavar="JOBS", help="the jobs file (.toml; see docs/guide.md, "
                                                     "Batches)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="worker processes of the local Dask cluster, one thread each "
                             "(default: the CPU count; 0: run the tasks one after the other "
                             "in this process, without Dask)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on an existing Dask cluster (tcp://host:8786) instead; its "
                             "workers must see the jobs file, the scenes and --out at the "
                             "same paths")
    parser.add_argument("--retries", type=int, default=0, metavar="N",
                        help="times a task whose worker died is tried again on another "
                             "(local cluster only; default 0: it is reported as failed)")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="output folder (default: the jobs file's batch.out)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _check_args(args: argparse.Namespace) -> None:
    if args.workers is not None and not 0 <= args.workers <= 256:
        raise UsageError(f"--workers {args.workers} is out of range [0, 256]", place="--workers",
                         fix="give a number of worker processes such as 2, or 0 for none")
    if args.workers is not None and args.scheduler:
        raise UsageError("--workers and --scheduler are given together", place="--workers",
                         fix="give --scheduler for an existing cluster, or --workers for a "
                             "local one")
    if not 0 <= args.retries <= 100:
        raise UsageError(f"--retries {args.retries} is out of range [0, 100]", place="--retries",
                         fix="give 0 (report a lost worker's task as failed) or a few")


def _out_root(args: argparse.Namespace, jobs: Jobs) -> Path:
    if args.out:
        return Path(args.out)
    if jobs.batch.out:
        return jobs.path.parent / jobs.batch.out
    return jobs.path.parent / f"batch-{jobs.path.stem}"


def run(args: argparse.Namespace) -> int:
    """Run a jobs file's tasks (on Dask, or in this process) and write ``batch.json``.

    The output folder gets one folder per job and output, each written as its
    own transaction, and ``batch.json``; a rerun skips the complete tasks.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (see :func:`add_arguments`).

    Returns
    -------
    int
        Exit code: 0 when every task is complete (failed tasks raise
        :class:`BatchError`, and the command line prints it as one line).
    """
    from tqdm import tqdm

    from skinwrinkles.commands import OUTPUTS, timings_apart
    from skinwrinkles.io.output import OutputDir, save_json
    _check_args(args)
    jobs = load_jobs(args.jobs)
    tasks = plan(jobs)
    root = _out_root(args, jobs)
    out_dir = OutputDir(root, "batch", owns=OUTPUTS["batch"], inputs=[jobs.path]).check()
    root_abs = str(root.resolve())
    t0 = time.perf_counter()
    bar = tqdm(total=len(tasks), desc="batch", unit="task", file=sys.stderr,
               disable=args.quiet or not sys.stderr.isatty(), leave=False)
    results: dict[str, dict] = {}
    in_process = args.workers == 0   # the library's warnings reach stderr themselves

    def done(task: dict, res: dict) -> None:
        results[task["id"]] = res
        if res["status"] == "failed":
            bar.write(f"skinwrinkles batch: task {task['id']} failed: {res['error']}",
                      file=sys.stderr)
            if res.get("traceback"):
                bar.write(res["traceback"].rstrip("\n"), file=sys.stderr)
        for m in res.get("messages", []) if not in_process else []:
            log.warning(f"{task['id']}: {m}")
        bar.update(1)

    try:
        if args.workers == 0:
            where = "this process (no Dask)"
            for task in tasks:
                done(task, run_task(task, root_abs))
        else:
            where = _on_dask(tasks, root_abs, args, done)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    entries = [{"id": t["id"], "job": t["job"], "output": t["output"], "folder": t["folder"],
                "frames": None if t["first"] is None else [t["first"], t["stop"] - 1],
                "status": results[t["id"]]["status"], "files": results[t["id"]]["files"],
                "error": results[t["id"]]["error"],
                "seconds": results[t["id"]].get("seconds"),
                "cpu_seconds": results[t["id"]].get("cpu_seconds"),
                "worker": results[t["id"]].get("worker"),
                "ran": results[t["id"]].get("ran")} for t in tasks]
    failed = [e for e in entries if e["status"] == "failed"]
    with out_dir as out:
        save_json(out.path("batch.json"), timings_apart({
            "jobs_file": str(jobs.path), "tasks": entries, "failed": len(failed),
            "wall_s": wall, "where": where,
            "note": "a task is complete when its stamp (batch-*.json in its folder) lists "
                    "files that still have the hashes it gives; a rerun skips those",
        }, "tasks[].seconds", "tasks[].cpu_seconds", "tasks[].worker", "tasks[].ran", "wall_s",
            "where"))
    ran = sum(1 for e in entries if results[e["id"]].get("ran"))
    print(f"batch {jobs.path.name}: {len(tasks)} tasks of {len(jobs.jobs)} jobs "
          f"({ran} run, {len(tasks) - ran} complete already) "
          f"{'in' if in_process else 'on'} {where} in {wall:.1f} s; "
          f"{len(failed)} failed; wrote {root / 'batch.json'}")
    if failed:
        codes = [results[e["id"]]["code"] or 1 for e in failed]
        names = ", ".join(e["id"] for e in failed[:4]) + (" ..." if len(failed) > 4 else "")
        raise BatchError(f"{len(failed)} of {len(tasks)} tasks failed ({names}); the other "
                         "tasks' outputs are complete", max(codes), file=str(jobs.path),
                         fix=f"see the lines above or {root / 'batch.json'}, then rerun the "
                             "same command: complete tasks are skipped")
    return 0


def _on_dask(tasks: list[dict], root: str, args: argparse.Namespace, done) -> str:
    """Run the tasks on a Dask cluster, calling ``done(task, result)`` as each ends."""
    import contextlib

    import dask
    from distributed import Client, LocalCluster, as_completed
    with contextlib.ExitStack() as stack:
        if args.scheduler:
            try:
                client = stack.enter_context(Client(args.scheduler, timeout="10s"))
            except (OSError, TimeoutError, ValueError) as e:
                raise UsageError(f"cannot reach the Dask scheduler at {args.scheduler} ({e})",
                                 place="--scheduler",
                                 fix="start one (dask scheduler; dask worker ADDRESS) or leave "
                                     "--scheduler out for a local cluster") from None
            where = f"the cluster at {args.scheduler}"
        else:
            n = args.workers or os.cpu_count() or 1
            stack.enter_context(dask.config.set({
                "distributed.scheduler.allowed-failures": args.retries}))
            cluster = stack.enter_context(LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                silence_logs=logging.CRITICAL))
            client = stack.enter_context(Client(cluster))
            where = f"{n} local worker{'s' if n != 1 else ''}"
        token = uuid.uuid4().hex[:8]
        futures = {client.submit(run_task, t, root, key=f"{t['id']} {token}", pure=False): t
                   for t in tasks}
        for fut in as_completed(list(futures)):
            task = futures[fut]
            if fut.status == "finished":
                done(task, fut.result())
                continue
            try:
                exc = fut.exception()
            except Exception as e:      # cancelled: the scheduler went away
                exc = e
            lost = type(exc).__name__ == "KilledWorker"
            done(task, {"id": task["id"], "status": "failed", "ran": True, "files": [],
                        "code": 4 if lost else 1, "worker": None, "seconds": None,
                        "error": ("the worker running it died (killed, or out of memory)"
                                  if lost else f"{type(exc).__name__}: {exc}"),
                        "messages": []})
    return where
