"""The main job: ``skinwrinkles demo --quick`` makes every figure the paper has."""

import html
import json
import re
import subprocess
import sys

import pytest

# the paper's figures the demo must reproduce (SPEC: "Figures to reproduce")
PAPER_FIGURES = ["3", "4a", "4b", "6", "7", "8b", "10", "11", "12a", "12b", "13", "14",
                 "15a", "15b", "15c", "15d", "16a", "16b", "16c", "16d", "17a", "17b"]


@pytest.fixture(scope="module")
def demo(demo_quick):
    """One demo run (about a minute) serves this file and test_gallery.py: conftest.demo_quick."""
    return demo_quick


def test_the_command_line_runs_the_demo_topics(tmp_path):
    """``python -m skinwrinkles demo`` as a user types it (one quick topic here; the whole
    demo runs once, in-process, for the other tests)."""
    out = tmp_path / "demo"
    r = subprocess.run([sys.executable, "-m", "skinwrinkles", "demo", "--quick", "--only", "mapping",
                        "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    meta = json.loads((out / "demo.json").read_text())
    assert {"3", "4a", "4b"} <= {f["key"] for f in meta["figures"]}
    assert "wrote" in r.stdout and (out / "index.html").is_file()


@pytest.mark.slow
def test_every_paper_figure_is_listed_with_its_file(demo):
    index = (demo / "index.html").read_text()
    meta = json.loads((demo / "demo.json").read_text())
    keys = {f["key"] for f in meta["figures"]}
    assert not set(PAPER_FIGURES) - keys, f"missing figures: {set(PAPER_FIGURES) - keys}"
    assert meta["failed_topics"] == [] and meta["missing_files"] == []
    for f in meta["figures"]:
        path = demo / f["file"]
        assert path.is_file() and path.stat().st_size > 0, f["file"]
        assert f'src="{html.escape(f["file"])}"' in index
    for key in PAPER_FIGURES:
        assert f'id="fig-{key}"' in index


@pytest.mark.slow
def test_timing_table_stands_beside_the_papers(demo):
    index = (demo / "index.html").read_text()
    assert "Timings: this run beside the paper" in index
    for paper in ("about 10 s", "6.4 fps", "5.0 fps"):
        assert paper in index
    rows = re.findall(r"<tr><td>(.*?)</td><td>(.*?)</td>", index)
    assert len(rows) >= 10
