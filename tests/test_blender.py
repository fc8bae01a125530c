"""Our OBJ + MTL and our GLB, imported by Blender itself (``bpy``, headless), wire the wrinkle
normal map: Principled BSDF Normal <- Normal Map node (strength 1) <- Image Texture of our
``normal.png``; and a Cycles frame of each (CPU, 8 samples, 128 x 128) is not blank.

Blender runs in a subprocess (``tools/blender_check.py``), so that its global state and its
numpy use stay out of the test process. ``bpy`` comes from PyPI (``pip install bpy``, Python
3.11; ``tools/setup.sh test`` installs it); without it the test is skipped.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("bpy") is None,
    reason="bpy (Blender as a Python module) is not installed: pip install bpy "
           "(Python 3.11; tools/setup.sh test installs it)")


def _lit_share(path):
    """Share of the render's pixels brighter than the black background, and their spread."""
    from PIL import Image
    img = np.asarray(Image.open(path).convert("RGB")).astype(float)
    assert img.shape == (128, 128, 3)
    return float((img.mean(-1) > 10).mean()), float(img.std())


def test_blender_wires_our_normal_map_and_renders(tmp_path):
    from skinwrinkles.cli import main
    for fmt in ("gltf", "obj"):
        assert main(["export", "forehead", "--out", str(tmp_path / fmt), "--format", fmt,
                     "--size", "32", "--quiet"]) == 0
    meshes = [tmp_path / "obj" / "wrinkled.obj", tmp_path / "gltf" / "wrinkled.glb"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "blender_check.py"),
                          *map(str, meshes), "--normal", str(tmp_path / "gltf" / "normal.png"),
                          "--render-dir", str(tmp_path / "render")],
                         capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    res = json.loads(run.stdout.strip().splitlines()[-1])
    for mesh in meshes:
        r = res[str(mesh)]
        assert len(r["objects"]) == 1 and len(r["materials"]) == 1, r
        (mat,) = r["materials"].values()
        assert mat["normal_input"] == "NORMAL_MAP", (mesh.name, mat)
        assert mat["strength"] == pytest.approx(1.0), (mesh.name, mat)
        assert mat["image_matches"], (mesh.name, mat)      # the pixels of our normal.png
        lit, spread = _lit_share(r["render"])
        assert 0.03 < lit < 0.97 and spread > 10, (mesh.name, lit, spread)
    # glTF says a normal texture is data; Blender's OBJ importer leaves it sRGB (the MTL
    # cannot say otherwise: its comment tells the artist)
    assert res[str(meshes[1])]["materials"]["forehead"]["colorspace"] == "Non-Color"
