"""ict: the bundled ICT-FaceKit forehead extract and the full-face loader."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skinwrinkles.core.errors import MeshError
from skinwrinkles.mesh.ict import (BROW_RAISE, BROW_SHAPES, brow_raise, load_ict, load_ict_full,
                              read_ict_obj)
from skinwrinkles.mesh.mesh import non_manifold_edges

ROOT = Path(__file__).resolve().parents[1]
# the full ICT-FaceKit (not bundled): $SKINWRINKLES_ICT_DIR, else shared/data/ict-facekit
# beside the checkout
SHARED = Path(os.environ.get("SKINWRINKLES_ICT_DIR") or ROOT.parent / "shared" / "data" / "ict-facekit")
needs_shared = pytest.mark.skipif(not (SHARED / "generic_neutral_mesh.obj.gz").is_file(),
                                  reason="the ICT-FaceKit folder is not on this machine")


def test_bundled_extract_is_a_forehead_in_mm():
    V, F, shapes, meta = load_ict()
    assert V.dtype == np.float64 and F.dtype == np.int64
    assert set(shapes) == set(BROW_SHAPES)
    assert all(d.shape == V.shape for d in shapes.values())
    assert F.min() == 0 and F.max() == len(V) - 1
    # a face-sized patch in millimetres, above the eyes (y >= 46 mm), facing +z
    ext = V.max(0) - V.min(0)
    assert 100 < ext[0] < 160 and 50 < ext[1] < 100
    assert V[:, 1].min() >= 45.9
    assert len(non_manifold_edges(F)) == 0
    assert meta["UV"].shape == (len(V), 2) and np.isfinite(meta["UV"]).all()
    assert (Path(meta["license"])).read_text().startswith("MIT License")


def test_brow_raise_moves_up_and_is_left_right_symmetric():
    V, F, shapes, _ = load_ict()
    D = brow_raise(shapes)
    # SPEC: a smooth motion of up to about 9 mm (here up to ~12 mm at the brows)
    assert 5.0 < np.linalg.norm(D, axis=1).max() < 20.0
    assert np.mean(D[:, 1]) > 0.5  # the brows go up
    # the _L shapes move the face's left (x > 0) side, the _R shapes its right side
    for name in ("browInnerUp", "browOuterUp", "browDown"):
        L = np.linalg.norm(shapes[name + "_L"], axis=1)
        R = np.linalg.norm(shapes[name + "_R"], axis=1)
        assert L[V[:, 0] > 5].sum() > 3 * L[V[:, 0] < -5].sum()
        assert R[V[:, 0] < -5].sum() > 3 * R[V[:, 0] > 5].sum()
    assert set(BROW_RAISE) <= set(BROW_SHAPES)


def test_read_ict_obj_triangulates_quads(tmp_path):
    p = tmp_path / "q.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                 "f 1/1 2/2 3/3 4/4\n")
    V, F, UV = read_ict_obj(p)
    assert F.tolist() == [[0, 1, 2], [0, 2, 3]]
    np.testing.assert_allclose(UV, [[0, 0], [1, 0], [1, 1], [0, 1]])


def test_full_loader_refuses_a_folder_without_the_kit(tmp_path):
    with pytest.raises(MeshError):
        load_ict_full(tmp_path)


@needs_shared
def test_bundled_extract_matches_the_kit():
    V, F, shapes, meta = load_ict()
    Vf, Ff, sf, _ = load_ict_full(SHARED, shapes=("browInnerUp_L", "browDown_R"), face_only=True)
    ids = meta["ids"]
    np.testing.assert_allclose(V, Vf[ids], atol=1e-4)
    np.testing.assert_allclose(shapes["browInnerUp_L"], sf["browInnerUp_L"][ids], atol=1e-4)
    np.testing.assert_allclose(shapes["browDown_R"], sf["browDown_R"][ids], atol=1e-4)
    assert Ff.max() < 9409


@needs_shared
@pytest.mark.slow
def test_extract_script_reproduces_the_bundled_bytes(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "tools" / "extract_ict.py"), "--src", str(SHARED),
                    "--dest", str(tmp_path)], check=True, capture_output=True)
    bundled = ROOT / "src" / "skinwrinkles" / "data" / "ict"
    for name in ("forehead.npz", "forehead.obj", "LICENSE", "PROVENANCE.md"):
        assert (tmp_path / name).read_bytes() == (bundled / name).read_bytes(), name
