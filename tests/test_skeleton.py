"""Skeleton: bone frames, forward kinematics, linear blend skinning."""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from skinwrinkles.core.errors import SceneError
from skinwrinkles.motion.skeleton import Skeleton, bone_frame, skin


def finger():
    """A three-bone finger along +y from the origin, 10 mm per bone."""
    names = ["finger2-1.L", "finger2-2.L", "finger2-3.L"]
    heads = np.array([[0, 0, 0], [0, 10, 0], [0, 20, 0]], float)
    tails = heads + [0, 10, 0]
    return Skeleton(names, np.array([-1, 0, 1]), heads, tails)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.floats(-3, 3))
def test_bone_frame_orthonormal_and_along_bone(v, roll):
    v = np.array(v)
    if np.linalg.norm(v) < 1e-3:
        return
    R = bone_frame(np.zeros(3), v, roll)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(R[:, 1], v / np.linalg.norm(v), atol=1e-9)


def test_bone_frame_identity_along_y():
    np.testing.assert_allclose(bone_frame(np.zeros(3), [0, 2, 0]), np.eye(3), atol=1e-12)


def test_rest_pose_is_identity():
    sk = finger()
    M = sk.skinning_matrices({})
    np.testing.assert_allclose(M, np.tile(np.eye(4), (3, 1, 1)), atol=1e-12)


def test_curl_about_local_x_moves_the_chain():
    sk = finger()
    h, t = sk.pose_points({"finger2-1.L": [90, 0, 0]})
    # the whole finger turns 90 degrees about x through the root: y -> z
    np.testing.assert_allclose(t[2], [0, 0, 30], atol=1e-9)
    # bone lengths are kept
    np.testing.assert_allclose(np.linalg.norm(t - h, axis=1), 10, atol=1e-9)
    # a middle-joint curl leaves the first bone where it was
    h2, t2 = sk.pose_points({"finger2-2.L": [45, 0, 0]})
    np.testing.assert_allclose(t2[0], [0, 10, 0], atol=1e-12)
    np.testing.assert_allclose(h2[2], [0, 10 + 10 * np.cos(np.pi / 4), 10 * np.sin(np.pi / 4)],
                               atol=1e-9)


def test_skin_one_hot_is_rigid_and_sparse_equals_dense():
    sk = finger()
    rng = np.random.default_rng(0)
    V = rng.random((50, 3)) * [4, 30, 4]
    W = np.zeros((50, 3))
    W[np.arange(50), np.clip((V[:, 1] // 10).astype(int), 0, 2)] = 1.0
    M = sk.skinning_matrices({"finger2-1.L": [30, 0, 0], "finger2-3.L": [50, 10, 0]})
    out = skin(V, W, M)
    out_sp = skin(V, sp.csr_matrix(W), M)
    np.testing.assert_allclose(out, out_sp, atol=1e-12)
    # every bone's vertices keep their distances
    for b in range(3):
        ids = W[:, b] == 1
        d0 = np.linalg.norm(V[ids][:, None] - V[ids][None], axis=2)
        d1 = np.linalg.norm(out[ids][:, None] - out[ids][None], axis=2)
        np.testing.assert_allclose(d0, d1, atol=1e-9)


def test_zero_weight_rows_stay():
    sk = finger()
    V = np.array([[1.0, 5, 0], [2, 25, 1]])
    W = np.array([[0.0, 0, 0], [0.5, 0.5, 0]])
    out = skin(V, W, sk.skinning_matrices({"finger2-1.L": [60, 0, 0]}))
    np.testing.assert_allclose(out[0], V[0])
    assert not np.allclose(out[1], V[1])


def test_unknown_bone_names_close_ones():
    sk = finger()
    with pytest.raises(SceneError) as e:
        sk.skinning_matrices({"finger2-2.l": [10, 0, 0]})
    assert "finger2-2.l" in str(e.value) and "finger2-2.L" in str(e.value)


@pytest.mark.parametrize("v", [[0.0625, -1.0, 0.0], [1e-7, -1.0, 2e-7], [0.0, -1.0, 0.0],
                               [1e-13, -3.0, 0.0]])
def test_bone_frame_near_minus_y(v):
    R = bone_frame(np.zeros(3), v, 0.3)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R[:, 1], np.array(v) / np.linalg.norm(v), atol=1e-12)


def _fk_scipy(sk, rotations):
    """Forward kinematics the plain way (scipy's Euler angles, matrix products in Python)."""
    from scipy.spatial.transform import Rotation
    k = len(sk)
    local = np.tile(np.eye(4), (k, 1, 1))
    for b, ang in rotations.items():
        local[sk.index[b], :3, :3] = Rotation.from_euler("XYZ", ang, degrees=True).as_matrix()
    G = np.empty((k, 4, 4))
    for i in sk.order:
        p = sk.parents[i]
        G[i] = (sk.local_rest[i] if p < 0 else G[p] @ sk.local_rest[i]) @ local[i]
    return G, G @ sk.rest_inv


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-180, 180), min_size=9, max_size=9), st.integers(0, 7))
def test_compiled_forward_kinematics_matches_scipy(angles, mask):
    sk = finger()
    rot = {n: angles[3 * i:3 * i + 3] for i, n in enumerate(sk.names) if mask & (1 << i)}
    G, S = _fk_scipy(sk, rot)
    np.testing.assert_allclose(sk.global_matrices(rot), G, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sk.skinning_matrices(rot), S, rtol=0, atol=1e-12)


def test_skin_threads_give_the_same_bytes():
    rng = np.random.default_rng(3)
    sk = finger()
    V = rng.normal(size=(200, 3)) * 10 + [0, 15, 0]
    W = sp.random(200, 3, density=0.7, random_state=4, format="csr")
    M = sk.skinning_matrices({"finger2-1.L": [30, 5, 0], "finger2-3.L": [50, 10, -20]})
    np.testing.assert_array_equal(skin(V, W, M, threads=1), skin(V, W, M, threads=2))
    np.testing.assert_allclose(skin(V, W, M), skin(V, W.toarray(), M), atol=1e-12)
