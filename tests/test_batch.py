"""``skinwrinkles batch``: the jobs file, tasks that a rerun skips, and a worker killed mid-batch.

The batch of these tests is one small job (the bundled finger, 64-texel maps,
64-pixel renders, 4 frames in chunks of 1): 10 tasks of under a second each.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skinwrinkles.commands.batch import load_jobs, plan
from skinwrinkles.core.errors import SceneError
from test_bad_inputs import run_cli

SRC = str(Path(__file__).resolve().parents[1] / "src")

JOB = """
[batch]
frames_per_task = 1

[[job]]
name = "finger"
scene = "finger"
outputs = ["fine", "animate", "render", "export"]
frames = 4
size = 64
render_size = 64
"""


def write_jobs(folder: Path, text: str = JOB) -> Path:
    p = folder / "jobs.toml"
    p.write_text(text)
    return p


def cli(argv: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
    """The command line in a process of its own (its Dask workers are its children)."""
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "skinwrinkles", *argv], env=env, text=True,
                          capture_output=True, timeout=timeout)


def contents(root: Path) -> dict[str, object]:
    """Every file under ``root``: its bytes, a JSON record without its ``timings``."""
    out: dict[str, object] = {}
    for p in sorted(root.rglob("*")):
        if p.is_dir() or ".staging-" in str(p):
            continue
        rel = p.relative_to(root).as_posix()
        if p.suffix == ".json" and not p.name.startswith("."):
            data = json.loads(p.read_text())
            data.pop("timings", None)
            out[rel] = data
        else:
            out[rel] = p.read_bytes()
    return out


def summary(root: Path) -> dict:
    return json.loads((root / "batch.json").read_text())


# ----------------------------------------------------------------------------- the jobs file

BAD = [
    ("[batchh]\n", "batchh", "unknown table", "did you mean [batch]"),
    ("[batch]\nframes_per_task = 0\n" + JOB.split("[batch]\nframes_per_task = 1\n")[1],
     "batch.frames_per_task", "out of range", "give a value in [1, 100000]"),
    ('[[job]]\nname = "a"\nscene = "hand"\noutput = ["fine"]\n', "job[0].output",
     "unknown key 'output'", "did you mean 'outputs'"),
    ('[[job]]\nname = "a"\nscene = "hand"\noutputs = ["fine", "bake"]\n', "job[0].outputs[1]",
     "'bake' is not an output", "map, fine, animate, render, export"),
    ('[[job]]\nname = "a/b"\nscene = "hand"\n', "job[0].name", "cannot be a folder name",
     "letters, digits"),
    ('[[job]]\nname = "a"\nscene = "hand"\n[[job]]\nname = "a"\nscene = "face"\n',
     "job[1].name", "also the name of job[0]", "its own name"),
    ('[[job]]\nname = "a"\nscene = "hand"\npreset = "smile"\n', "job[0].preset",
     "not a skeleton animation", "fist"),
    ('[[job]]\nname = "a"\nscene = "hand"\nsize = 8\n', "job[0].size",
     "out of range [16, 8192]", "0 for the scene's own"),
    ('[[job]]\nname = "a"\nscene = "hand"\nframes = -1\n', "job[0].frames", "out of range",
     "[0, 100000]"),
    ('[[job]]\nscene = "hand"\n', "job[0].name", "missing key 'name'", "add name"),
    ('[batch]\n', "job", "no jobs", "[[job]]"),
    ('[[job]]\nname = "a"\nscene = "nosuch.toml"\n', None, "no such scene file",
     "check the path"),
]


@pytest.mark.parametrize("text,place,problem,fix", BAD)
def test_bad_jobs_file_names_file_key_and_fix(tmp_path, text, place, problem, fix):
    """A wrong key or value: one SceneError naming the file, the key, the problem and the fix."""
    path = write_jobs(tmp_path, text)
    with pytest.raises(SceneError) as e:
        load_jobs(path)
    line = e.value.line()
    assert problem in line and fix in line, line
    if place is not None:
        assert e.value.file == str(path) and e.value.place == place, line
    else:
        assert "nosuch.toml" in line


def test_bad_jobs_file_is_one_line_exit_2(tmp_path):
    path = write_jobs(tmp_path, '[[job]]\nname = "a"\nscene = "hand"\noutputs = ["bake"]\n')
    code, out, err = run_cli(["batch", str(path), "--workers", "0"])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("skinwrinkles batch: error: ") and "job[0].outputs[0]" in lines[0]
    assert "Traceback" not in err and not (tmp_path / "batch-jobs").exists()


def test_guide_documents_every_key():
    """docs/guide.md's Batches section names every key of [batch] and [[job]]."""
    import dataclasses

    from skinwrinkles.commands.batch import BatchSpec, JobSpec
    guide = (Path(__file__).resolve().parents[1] / "docs" / "guide.md").read_text()
    section = guide.split("## Batches", 1)[1].split("\n## ", 1)[0]
    for cls in (BatchSpec, JobSpec):
        for f in dataclasses.fields(cls):
            assert f"\n{f.name} = " in section, f.name


def test_example_batch_is_valid():
    """examples/batch.toml loads, and plans into tasks of every output."""
    jobs = load_jobs(Path(__file__).resolve().parents[1] / "examples" / "batch.toml")
    assert {t["output"] for t in plan(jobs)} == {"map", "fine", "animate", "render", "export"}


def test_plan_splits_frames_into_chunks(tmp_path):
    """One task per output, animate and render in chunks of frames_per_task frames."""
    jobs = load_jobs(write_jobs(tmp_path, JOB.replace("frames_per_task = 1",
                                                      "frames_per_task = 3")))
    ids = [t["id"] for t in plan(jobs)]
    assert ids == ["finger/fine", "finger/animate[0000-0002]", "finger/animate[0003-0003]",
                   "finger/render[0000-0002]", "finger/render[0003-0003]", "finger/export"]
    assert all(t["scene_sha256"] for t in plan(jobs))


# ----------------------------------------------------------------------------- in one process

def test_rerun_skips_complete_tasks_and_redoes_a_damaged_one(tmp_path):
    """--workers 0: a rerun runs nothing; a changed file makes its task (only) run again."""
    jobs = write_jobs(tmp_path, JOB.replace('"fine", "animate", "render", "export"',
                                            '"fine", "animate"'))
    out = tmp_path / "out"
    code, _, err = run_cli(["batch", str(jobs), "--workers", "0", "--out", str(out), "--quiet"])
    assert code == 0, err
    first = contents(out)
    s = summary(out)
    assert [t["status"] for t in s["tasks"]] == ["done"] * 5
    assert s["timings"]["tasks[].ran"] == [True] * 5
    assert "finger/animate/height_0002.png" in s["tasks"][3]["files"]

    code, _, err = run_cli(["batch", str(jobs), "--workers", "0", "--out", str(out), "--quiet"])
    assert code == 0, err
    assert summary(out)["timings"]["tasks[].ran"] == [False] * 5
    assert contents(out) == first

    damaged = out / "finger" / "animate" / "height_0002.png"
    damaged.write_bytes(damaged.read_bytes()[:-10])
    code, _, err = run_cli(["batch", str(jobs), "--workers", "0", "--out", str(out), "--quiet"])
    assert code == 0, err
    assert summary(out)["timings"]["tasks[].ran"] == [False, False, False, True, False]
    assert contents(out) == first


def test_chunks_are_the_animate_and_render_commands_frames(tmp_path):
    """Baked sequence and render in chunks: the bytes the commands write in one go."""
    jobs = write_jobs(tmp_path, JOB.replace('"fine", "animate", "render", "export"',
                                            '"animate", "render"'))
    out = tmp_path / "out"
    code, _, err = run_cli(["batch", str(jobs), "--workers", "0", "--out", str(out), "--quiet"])
    assert code == 0, err
    code, _, err = run_cli(["animate", "finger", "--out", str(tmp_path / "a"), "--frames", "4",
                            "--size", "64", "--quiet"])
    assert code == 0, err
    code, _, err = run_cli(["render", "finger", "--out", str(tmp_path / "r"), "--frames", "4",
                            "--size", "64", "--texture-size", "64", "--no-video"])
    assert code == 0, err
    for i in range(4):
        for name in (f"frame_{i:04d}.obj", f"height_{i:04d}.png"):
            assert (out / "finger" / "animate" / name).read_bytes() == \
                (tmp_path / "a" / name).read_bytes(), name
        name = f"frame_{i:04d}.png"
        assert (out / "finger" / "render" / name).read_bytes() == \
            (tmp_path / "r" / name).read_bytes(), name


# ----------------------------------------------------------------------------- on Dask

def test_killed_worker_is_reported_and_the_rerun_completes_identical_bytes(tmp_path):
    """A cluster of 2 workers; one is killed (SIGKILL) while it runs a task: that task is
    reported as failed (one line, exit 4, no traceback) and the others complete; the rerun
    skips the complete tasks, redoes the rest, and every output has the bytes of a
    one-process run (--workers 0)."""
    import dask
    from distributed import Client, LocalCluster
    jobs = write_jobs(tmp_path)
    out, ref = tmp_path / "out", tmp_path / "ref"
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                         dashboard_address=None) as cluster, Client(cluster) as client:
        client.wait_for_workers(2, timeout=60)
        env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
        proc = subprocess.Popen([sys.executable, "-m", "skinwrinkles", "batch", str(jobs),
                                 "--scheduler", cluster.scheduler_address, "--out", str(out)],
                                env=env, text=True, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
        killed = None
        t0 = time.monotonic()
        while killed is None and proc.poll() is None and time.monotonic() - t0 < 90:
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed = busy[0]
            time.sleep(0.02)
        stdout, stderr = proc.communicate(timeout=120)
        assert killed is not None, "no task was seen running"
        assert proc.returncode == 4, stderr
        assert "Traceback" not in stderr, stderr
        lines = [ln for ln in stderr.splitlines() if ln.strip()]
        failed = [ln for ln in lines if "failed: the worker running it died" in ln]
        assert failed and lines[-1].startswith("skinwrinkles batch: error: "), stderr
        assert f"{len(failed)} of 10 tasks failed" in lines[-1] and "rerun" in lines[-1]
        s = summary(out)
        assert s["failed"] == len(failed) and 0 < len(failed) < 10
        assert {t["id"] for t in s["tasks"] if t["status"] == "failed"} == \
            {ln.split("task ", 1)[1].split(" failed")[0] for ln in failed}

        r = cli(["batch", str(jobs), "--scheduler", cluster.scheduler_address, "--out",
                 str(out), "--quiet"])
    assert r.returncode == 0, r.stderr
    s = summary(out)
    assert s["failed"] == 0
    ran = s["timings"]["tasks[].ran"]
    assert sum(ran) >= len(failed) and not all(ran)       # the complete ones were skipped

    code, _, err = run_cli(["batch", str(jobs), "--workers", "0", "--out", str(ref), "--quiet"])
    assert code == 0, err
    got, want = contents(out), contents(ref)
    assert sorted(got) == sorted(want)
    for name in want:
        assert got[name] == want[name], name
    assert not list(out.rglob(".staging-*"))


@pytest.mark.slow
def test_local_cluster_gives_the_bytes_of_one_process(tmp_path):
    """--workers 2 (a LocalCluster the command starts) and --workers 0: the same outputs."""
    jobs = write_jobs(tmp_path, JOB.replace('"fine", "animate", "render", "export"',
                                            '"map", "render"'))
    r = cli(["batch", str(jobs), "--workers", "2", "--out", str(tmp_path / "w2"), "--quiet"])
    assert r.returncode == 0, r.stderr
    assert len(set(summary(tmp_path / "w2")["timings"]["tasks[].worker"])) == 2
    code, _, err = run_cli(["batch", str(jobs), "--workers", "0", "--out",
                            str(tmp_path / "w0"), "--quiet"])
    assert code == 0, err
    assert contents(tmp_path / "w2") == contents(tmp_path / "w0")
