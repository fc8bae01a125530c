"""Offscreen rendering: reference images, bump mapping, skin colour, BRDFs, shadows."""

import dataclasses
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skinwrinkles.render.camera import OrbitCamera
from skinwrinkles.core.errors import SceneError
from skinwrinkles.dynamics.modulation import modulation
from skinwrinkles.core.params import from_mapping
from skinwrinkles.render.renderer import (SKIN_LOBES, RenderParams, Renderer, _split_seam,
                                   vertex_normals)
from skinwrinkles.render.skin_color import SkinColor

REF = Path(__file__).parent / "reference"
UPDATE = os.environ.get("SKINWRINKLES_UPDATE_REFERENCES") == "1"


@pytest.fixture(scope="module")
def rend():
    r = Renderer(size=128)
    yield r
    r.release()


def grid(n=33, half=50.0, dome=0.0):
    """A square (2 half mm) in the plane z = 0 (optionally domed), UV = its xy."""
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    UV = np.c_[u.ravel(), v.ravel()]
    x, y = (UV[:, 0] - 0.5) * 2 * half, (UV[:, 1] - 0.5) * 2 * half
    z = dome * np.exp(-(x ** 2 + y ** 2) / (0.8 * half) ** 2)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.r_[np.c_[a, b, d], np.c_[a, d, c]]
    return np.c_[x, y, z], F, UV


def stripes(size=128, period=16, width=3, depth=0.6, axis=1, offset=4):
    h = np.ones((size, size))
    for k in range(offset, size, period):
        if axis == 1:
            h[:, k:k + width] = 1 - depth
        else:
            h[k:k + width, :] = 1 - depth
    return h


def render(rend, V, F, UV, h1=None, h2=None, s=None, params=None, skin=None, cam=None,
           r=0.5, wrap_u=False):
    params = params or RenderParams(size=128)
    rend.set_mesh(F, UV, wrap_u=wrap_u)
    rend.set_heights(np.ones((1, 1)) if h1 is None else h1, h2, r=r)
    rend.update(V, None, s)
    cam = cam or OrbitCamera.from_params(params, V)
    rend.draw(params, cam, skin or SkinColor())
    return rend.read().astype(np.int16)


def skin_mask(img, bg):
    return np.any(np.abs(img - np.asarray(bg) * 255) > 2, axis=-1)


def mad(a, b):
    return float(np.abs(a.astype(np.float64) - b).mean())


# --------------------------------------------------------------- reference images
# A shift of the camera by one pixel changes these scenes' images by
# (measured here) several grey levels on average; re-rendering on the same
# kind of machine changes them by 0. The threshold lies between, with margin.
REF_TOL = 0.4


def pixel_pan(cam, size):
    """Move the camera target by one pixel's width at the target's distance."""
    c = dataclasses.replace(cam, target=np.array(cam.target, dtype=float))
    w = 2 * c.distance * math.tan(math.radians(c.fov) / 2) / size
    c.pan(w / c.distance, 0.0)
    return c


def reference_scene_synthetic(rend):
    V, F, UV = grid(dome=25.0)
    h1 = stripes(128, period=12, width=3, depth=0.6, axis=1)
    h2 = stripes(128, period=20, width=2, depth=0.5, axis=0)
    p = RenderParams(size=128, azimuth=25, elevation=30, bump=0.8, brdf="phong")
    return V, F, UV, h1, h2, p


def check_reference(name, img):
    path = REF / f"{name}.png"
    import imageio.v3 as iio
    if UPDATE:
        from skinwrinkles.io.output import save_png8
        save_png8(path, img.astype(np.uint8))
    assert path.exists(), f"missing reference {path}; regenerate with SKINWRINKLES_UPDATE_REFERENCES=1"
    ref = iio.imread(path).astype(np.int16)[..., :3]
    assert ref.shape == img.shape
    return mad(img, ref)


def test_synthetic_matches_reference_and_one_pixel_shift_breaks_it(rend):
    V, F, UV, h1, h2, p = reference_scene_synthetic(rend)
    cam = OrbitCamera.from_params(p, V)
    img = render(rend, V, F, UV, h1, h2, params=p, cam=cam)
    assert mad(img, render(rend, V, F, UV, h1, h2, params=p, cam=cam)) == 0  # deterministic
    assert check_reference("synthetic_dome", img) < REF_TOL
    shifted = render(rend, V, F, UV, h1, h2, params=p, cam=pixel_pan(cam, p.size))
    assert mad(img, shifted) > 3 * REF_TOL


# --------------------------------------------------------------- bump mapping
def pixel_uv(cam, size, z=0.0, half=50.0):
    """Texture coordinates seen at each pixel centre of a flat grid (z = 0), or NaN."""
    M = np.linalg.inv(cam.projection_matrix(1.0) @ cam.view_matrix())
    j, i = np.mgrid[0:size, 0:size]
    ndc = np.stack([(i + 0.5) / size * 2 - 1, 1 - (j + 0.5) / size * 2], -1)
    def unproject(zn):
        p = np.concatenate([ndc, np.full(ndc.shape[:2] + (1,), zn), np.ones(ndc.shape[:2] + (1,))], -1)
        q = p @ M.T
        return q[..., :3] / q[..., 3:]
    a, b = unproject(-1.0), unproject(1.0)
    t = (z - a[..., 2]) / (b[..., 2] - a[..., 2])
    P = a + t[..., None] * (b - a)
    uv = (P[..., :2] + half) / (2 * half)
    uv[(uv < 0).any(-1) | (uv > 1).any(-1)] = np.nan
    return uv


def furrow_mask(h, uv):
    """Pixels within reach of a furrow texel (h < 1): the finite differences and the
    mipmap filter reach about two pixel footprints (in texels) plus one texel."""
    from scipy.ndimage import distance_transform_edt
    S = h.shape[0]
    dist = distance_transform_edt(h >= 1)          # texels to the nearest furrow texel
    ok = ~np.isnan(uv[..., 0])
    t = np.nan_to_num(uv) * S
    rho = np.maximum(np.linalg.norm(np.gradient(t, axis=1), axis=-1),
                     np.linalg.norm(np.gradient(t, axis=0), axis=-1))
    rho = np.nan_to_num(rho, nan=S)
    col = np.clip(np.floor(t[..., 0]).astype(int), 0, S - 1)
    row = np.clip(np.floor(S - t[..., 1]).astype(int), 0, S - 1)
    reach = 2.0 * np.maximum(rho, 1.0) + 1.5
    return ok & (dist[row, col] <= reach), ok


def test_bump_off_changes_pixels_only_where_wrinkles_are(rend):
    V, F, UV = grid()
    h = np.ones((128, 128))
    h[:, 40:44] = 0.3            # one vertical furrow (u ~ 0.32)
    h[90:93, 70:128] = 0.5        # a horizontal one on the right (v ~ 0.28)
    p = RenderParams(size=128, azimuth=10, elevation=20, bump=1.0)
    cam = OrbitCamera.from_params(p, V)
    on = render(rend, V, F, UV, h, params=p, cam=cam)
    off = render(rend, V, F, UV, h, params=dataclasses.replace(p, bump_enabled=False), cam=cam)
    mask, inside = furrow_mask(h, pixel_uv(cam, 128))
    diff = np.abs(on - off).max(-1)
    assert diff[~mask].max() <= 1, "bump mapping changed pixels away from the furrows"
    assert (diff[mask] > 4).mean() > 0.3, "bump mapping did not show the furrows"
    # with no furrow at all the two are equal
    flat = render(rend, V, F, UV, np.ones((128, 128)), params=p, cam=cam)
    assert np.abs(flat - off).max() <= 1


def test_bump_strength_scales_the_relief(rend):
    V, F, UV = grid()
    h = stripes(128)
    p = RenderParams(size=128, elevation=20)
    cam = OrbitCamera.from_params(p, V)
    off = render(rend, V, F, UV, h, params=dataclasses.replace(p, bump_enabled=False), cam=cam)
    d = [mad(render(rend, V, F, UV, h, params=dataclasses.replace(p, bump=b), cam=cam), off)
         for b in (0.0, 0.2, 0.6, 2.0)]
    assert d[0] <= 0.01
    assert d[0] < d[1] < d[2] < d[3]


def test_modulation_per_fragment_follows_shrinkage(rend):
    """M(s) scales each field: r = 0 and stretched skin (s < 0) hide the wrinkles;
    shrunk skin (s = 1) shows them at full height, deeper than at rest (M = r)."""
    V, F, UV = grid()
    h1, h2 = stripes(128, axis=1), stripes(128, axis=0, period=20)
    p = RenderParams(size=128, elevation=15, bump=0.8)
    cam = OrbitCamera.from_params(p, V)
    off = render(rend, V, F, UV, h1, h2, params=dataclasses.replace(p, bump_enabled=False), cam=cam)
    n = len(V)
    stretched = np.full((n, 2), -0.5)
    assert np.abs(render(rend, V, F, UV, h1, h2, stretched, params=p, cam=cam, r=0.0) - off).max() <= 1
    rest = mad(render(rend, V, F, UV, h1, h2, np.zeros((n, 2)), params=p, cam=cam, r=0.5), off)
    full = mad(render(rend, V, F, UV, h1, h2, np.ones((n, 2)), params=p, cam=cam, r=0.5), off)
    assert 0 < rest < full
    # r = 1: full height whatever the shrinkage (the paper's finger-joint setting)
    a = render(rend, V, F, UV, h1, h2, stretched, params=p, cam=cam, r=1.0)
    b = render(rend, V, F, UV, h1, h2, np.ones((n, 2)), params=p, cam=cam, r=1.0)
    assert np.abs(a - b).max() <= 1
    # each field follows its own shrinkage: shrink only field 1 (vertical stripes)
    only1 = np.c_[np.ones(n), np.full(n, -0.5)]
    img = render(rend, V, F, UV, h1, h2, only1, params=p, cam=cam, r=0.0)
    ref1 = render(rend, V, F, UV, h1, None, np.ones((n, 2)), params=p, cam=cam, r=0.0)
    assert np.abs(img - ref1).max() <= 1


def test_shader_modulation_matches_python_modulation():
    # the GLSL M(s) is the same formula as skinwrinkles.modulation (checked on its code)
    src = (Path(__file__).parents[1] / "src/skinwrinkles/render/shaders/skin.frag.glsl").read_text()
    assert "r + (1.0 - r) * s" in src and "r * exp((1.0 - r) * s / r)" in src
    s = np.array([-2.0, -0.5, 0.0, 0.3, 1.0, 1.5])
    r = 0.5
    glsl = np.where(np.minimum(s, 1) >= 0, r + (1 - r) * np.minimum(s, 1),
                    r * np.exp((1 - r) * s / r))
    np.testing.assert_allclose(glsl, modulation(s, r))


# --------------------------------------------------------------- skin colour
def test_more_melanin_darker_more_hemoglobin_redder(rend):
    V, F, UV = grid(dome=20.0)
    p = RenderParams(size=96, elevation=20)
    cam = OrbitCamera.from_params(p, V)
    imgs = {}
    for m, h in ((0.1, 0.3), (0.6, 0.3), (0.1, 0.8)):
        img = render(rend, V, F, UV, params=p, cam=cam, skin=SkinColor(melanin=m, hemoglobin=h))
        imgs[m, h] = img[skin_mask(img, p.background)].astype(float)
    lum = {k: (v @ [0.2126, 0.7152, 0.0722]).mean() for k, v in imgs.items()}
    red = {k: v[:, 0].mean() / (v[:, 1].mean() + v[:, 2].mean()) for k, v in imgs.items()}
    assert lum[0.6, 0.3] < lum[0.1, 0.3] - 10
    assert red[0.1, 0.8] > red[0.1, 0.3] * 1.05


# --------------------------------------------------------------- BRDFs
def centre_pixel_setup(rend, brdf, ambient=0.0):
    V, F, UV = grid()
    p = RenderParams(size=64, brdf=brdf, ambient=ambient, bump_enabled=False,
                     light_dir=[0.6, 0.0, 0.8], elevation=30.0, azimuth=0.0)
    cam = OrbitCamera.from_params(p, V)
    skin = SkinColor(melanin=0.3, hemoglobin=0.3)
    img = render(rend, V, F, UV, params=p, cam=cam, skin=skin)
    # the centre pixel sees the grid's centre, normal +z
    eye = cam.eye()
    Vd = eye / np.linalg.norm(eye)
    L = cam.view_matrix()[:3, :3].T @ np.array(p.light_dir)
    L /= np.linalg.norm(L)
    c = img[31:33, 31:33].reshape(-1, 3).mean(0) / 255
    return p, skin.rgb(), Vd, L, c


def test_lafortune_matches_the_formula(rend):
    p, rho, Vd, L, c = centre_pixel_setup(rend, "lafortune")
    Nz = np.array([0, 0, 1.0])
    uz, vz = L @ Nz, Vd @ Nz
    uvxy = L @ Vd - uz * vz
    f = rho / np.pi
    for lobe in SKIN_LOBES:
        lobe = np.array(lobe)
        base = lobe[0:3] * uvxy + lobe[3:6] * uz * vz
        f = f + np.maximum(base, 0) ** lobe[6:9]
    want = np.clip(np.pi * f * uz * p.light_intensity, 0, 1)
    np.testing.assert_allclose(c, want, atol=2.5 / 255)


def test_phong_matches_the_formula(rend):
    p, rho, Vd, L, c = centre_pixel_setup(rend, "phong", ambient=0.2)
    H = (L + Vd) / np.linalg.norm(L + Vd)
    nl = L[2]
    want = np.clip(0.2 * rho + (rho * nl + p.specular * max(H[2], 0) ** p.shininess)
                   * p.light_intensity, 0, 1)
    np.testing.assert_allclose(c, want, atol=2.5 / 255)


def test_lafortune_forward_scattering_at_grazing_light(rend):
    """The skin lobes brighten forward scattering at grazing angles over a
    Lambertian surface of the same albedo, and hardly change head-on light."""
    V, F, UV = grid()
    base = dict(size=64, ambient=0.0, bump_enabled=False, elevation=75.0)
    cam = OrbitCamera.from_params(RenderParams(**base), V)
    R = cam.view_matrix()[:3, :3]
    def pair(L_world):
        L = R @ (np.asarray(L_world) / np.linalg.norm(L_world))
        kw = dict(base, light_dir=[float(x) for x in L])
        laf = render(rend, V, F, UV, params=RenderParams(brdf="lafortune", **kw), cam=cam)
        lam = render(rend, V, F, UV, params=RenderParams(brdf="phong", specular=0.0, **kw), cam=cam)
        m = skin_mask(lam, RenderParams().background)
        return laf[m].mean(), lam[m].mean()
    laf, lam = pair([0.0, -0.95, 0.3])   # grazing light from the far side
    assert laf > lam * 1.15
    laf, lam = pair([0.0, 0.0, 1.0])     # light along the normal
    assert abs(laf - lam) < 0.1 * lam


# --------------------------------------------------------------- shadows
def test_shadow_map_darkens_what_is_behind_an_occluder(rend):
    V, F, UV = grid()
    # a small square 30 mm above the middle of the plane occludes the light
    Vb, Fb, UVb = grid(n=5, half=12.0)
    Vb[:, 2] += 30.0
    V2 = np.r_[V, Vb]
    F2 = np.r_[F, Fb + len(V)]
    UV2 = np.r_[UV, UVb]
    p = RenderParams(size=128, elevation=60, ambient=0.2)
    cam = OrbitCamera.from_params(p, V2)
    # light along the plane's normal (world +z), seen from 30 degrees off it
    p.light_dir = [float(x) for x in cam.view_matrix()[:3, :3] @ [0.0, 0.0, 1.0]]
    no = render(rend, V2, F2, UV2, params=p, cam=cam)
    sh = render(rend, V2, F2, UV2, params=dataclasses.replace(p, shadows=True), cam=cam)
    diff = (no - sh).sum(-1)
    assert diff.min() >= -3            # shadows only darken
    dark = diff > 30
    assert 0.005 < dark.mean() < 0.3   # a shadow of about the occluder's size


# --------------------------------------------------------------- mesh plumbing
def test_seam_split_keeps_triangles_short_in_u():
    n = 24
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.c_[np.cos(a), np.sin(a)]
    V = np.r_[np.c_[ring, np.zeros(n)], np.c_[ring, np.ones(n)]]
    UV = np.r_[np.c_[a / (2 * np.pi), np.zeros(n)], np.c_[a / (2 * np.pi), np.ones(n)]]
    i = np.arange(n)
    j = (i + 1) % n
    F = np.r_[np.c_[i, j, j + n], np.c_[i, j + n, i + n]]
    F2, UV2, vmap = _split_seam(F, UV)
    cu = UV2[F2, 0]
    assert (cu.max(1) - cu.min(1)).max() < 0.5
    np.testing.assert_array_equal(vmap[:len(V)], np.arange(len(V)))
    np.testing.assert_allclose(UV2[:, 1], UV[vmap, 1])
    np.testing.assert_allclose(UV2[:, 0] % 1.0, UV[vmap, 0] % 1.0, atol=1e-6)
    # the same triangles, through vmap
    np.testing.assert_array_equal(vmap[F2], F)


def test_cylinder_with_wrapped_u_renders_no_seam_streak(rend):
    n, k = 48, 12
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    zs = np.linspace(-40, 40, k)
    V = np.array([[30 * math.sin(t), z, 30 * math.cos(t)] for z in zs for t in a])
    UV = np.array([[t / (2 * np.pi), (z + 40) / 80] for z in zs for t in a])
    F = []
    for r in range(k - 1):
        for c in range(n):
            p0, p1 = r * n + c, r * n + (c + 1) % n
            F += [[p0, p1, p1 + n], [p0, p1 + n, p0 + n]]
    F = np.array(F)
    h = stripes(128, period=16, axis=1)
    p = RenderParams(size=128, azimuth=0.0)  # the seam (u = 0) faces the camera
    img = render(rend, V, F, UV, h, params=p, wrap_u=True)
    flat = render(rend, V, F, UV, h, params=dataclasses.replace(p, bump_enabled=False), wrap_u=True)
    col = np.abs(img - flat).max(-1)[30:98, 60:68]
    # without the split the seam triangles would sample the whole texture across
    # the middle columns; with it the stripes there look like anywhere else
    whole = np.abs(img - flat).max(-1)[30:98, 40:88]
    assert col.mean() < 3 * whole.mean() + 2


def test_vertex_normals_of_a_plane_and_a_sphere_cap():
    V, F, UV = grid()
    N = vertex_normals(V, F)
    np.testing.assert_allclose(np.abs(N[:, 2]), 1.0)
    V, F, UV = grid(dome=20.0)
    N = vertex_normals(V, F)
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0)


def test_update_checks_the_vertex_count(rend):
    V, F, UV = grid()
    rend.set_mesh(F, UV)
    with pytest.raises(ValueError):
        rend.update(V[:-1])


def test_render_params_validation():
    p = from_mapping(RenderParams, {"brdf": "lafortune", "size": 256}, where="render")
    assert p.size == 256 and len(p.lafortune_lobes) == 3
    with pytest.raises(SceneError, match="render.brdf"):
        from_mapping(RenderParams, {"brdf": "cook"}, where="render")
    with pytest.raises(SceneError):
        from_mapping(RenderParams, {"light_dir": [0, 0, 0]}, where="render")
    with pytest.raises(SceneError, match="9 numbers"):
        from_mapping(RenderParams, {"lafortune_lobes": [[1, 2, 3]]}, where="render")
    with pytest.raises(SceneError):
        from_mapping(RenderParams, {"target": [1, 2]}, where="render")


def test_offscreen_size_follows_params(rend):
    V, F, UV = grid(n=9)
    img = render(rend, V, F, UV, params=RenderParams(size=48))
    assert img.shape == (48, 48, 3)
    img = render(rend, V, F, UV, params=RenderParams(size=128))
    assert img.shape == (128, 128, 3)


# --------------------------------------------------------------- the bundled hand
def bundled_hand():
    """The bundled back of the hand with a plain planar map along its plane normal (no other
    module's tuning involved) and synthetic crossing furrows."""
    from skinwrinkles.mesh.parts import load_part
    part = load_part("hand_dorsal")        # the back of the hand alone (the references)
    n = np.asarray(part.meta["plane_normal"], dtype=float)
    n /= np.linalg.norm(n)
    e1 = np.cross(n, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    P = np.c_[part.V @ e1, part.V @ e2]
    P -= P.min(0)
    UV = 0.05 + 0.9 * P / P.max()
    S = 256
    j, i = np.mgrid[0:S, 0:S]
    h1 = np.where(((i + 0.6 * j) % 14) < 2.5, 0.5, 1.0)
    h2 = np.where(((i - 0.8 * j) % 19) < 2.0, 0.6, 1.0)
    az, el = OrbitCamera.angles_of(n)
    return part, UV, h1, h2, az, el


@pytest.mark.parametrize("name, changes", [
    ("hand_phong", {"brdf": "phong"}),
    ("hand_lafortune_shadows", {"brdf": "lafortune", "shadows": True, "elevation": 10.0}),
    ("hand_skin", {}),
    ("hand_skin_fast", {"quality": "fast"}),
    ("hand_skin_high_shadows", {"quality": "high", "shadows": True, "elevation": 10.0}),
])
def test_bundled_hand_matches_reference(rend, name, changes):
    part, UV, h1, h2, az, el = bundled_hand()
    p = RenderParams(size=160, azimuth=az, elevation=el, roll=170.0, bump=0.5)
    p = dataclasses.replace(p, **changes)
    cam = OrbitCamera.from_params(p, part.V)
    img = render(rend, part.V, part.F, UV, h1, h2, params=p, cam=cam,
                 skin=SkinColor(melanin=0.2, hemoglobin=0.3))
    assert check_reference(name, img) < REF_TOL
    # one pixel of camera motion breaks the match
    shifted = render(rend, part.V, part.F, UV, h1, h2, params=p, cam=pixel_pan(cam, p.size),
                     skin=SkinColor(melanin=0.2, hemoglobin=0.3))
    assert mad(img, shifted) > 2 * REF_TOL


def test_bundled_hand_bump_off_differs_only_on_the_hand(rend):
    part, UV, h1, h2, az, el = bundled_hand()
    p = RenderParams(size=128, azimuth=az, elevation=el, bump=0.5)
    cam = OrbitCamera.from_params(p, part.V)
    on = render(rend, part.V, part.F, UV, h1, h2, params=p, cam=cam)
    off = render(rend, part.V, part.F, UV, h1, h2, params=dataclasses.replace(p, bump_enabled=False), cam=cam)
    hand = skin_mask(off, p.background)
    d = np.abs(on - off).max(-1)
    assert d[~hand].max() <= 1
    assert (d[hand] > 3).mean() > 0.05


def test_roll_turns_the_image():
    cam = OrbitCamera(azimuth=30, elevation=20, distance=100.0)
    a = cam.view_matrix()
    cam.roll = 90.0
    b = cam.view_matrix()
    np.testing.assert_allclose(b[:3, 3], [-a[1, 3], a[0, 3], a[2, 3]], atol=1e-9)
    np.testing.assert_allclose(b[2], a[2])
    np.testing.assert_allclose(b[:3, :3] @ b[:3, :3].T, np.eye(3), atol=1e-12)


def test_camera_looks_at_the_target_from_its_distance():
    cam = OrbitCamera(azimuth=40, elevation=-25, distance=250.0, target=np.array([1.0, 2, 3]))
    assert np.isclose(np.linalg.norm(cam.eye() - cam.target), 250.0)
    clip = cam.projection_matrix(1.0) @ cam.view_matrix() @ np.r_[cam.target, 1.0]
    np.testing.assert_allclose(clip[:2] / clip[3], 0.0, atol=1e-9)
    az, el = OrbitCamera.angles_of(cam.eye() - cam.target)
    assert np.isclose(az, 40) and np.isclose(el, -25)


# --------------------------------------------------------------- the render command
def test_render_command_writes_frames_video_and_timings(tmp_path):
    import json
    from skinwrinkles.cli import main
    out = tmp_path / "r"
    # the finger: small, animated, and a cylindrical map (u wraps)
    rc = main(["render", "finger", "--out", str(out), "--frames", "3", "--size", "64",
               "--texture-size", "64"])
    assert rc == 0
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["frame_0000.png", "frame_0001.png", "frame_0002.png", "render.json",
                     "render.mp4"]
    rec = json.loads((out / "render.json").read_text())
    assert rec["frames"] == 3 and rec["size"] == 64
    for key in ("fps", "median_update_ms", "median_draw_ms"):
        assert key in rec["timings"]          # this run's timings, kept apart
    for key in ("gl_renderer", "triangles"):
        assert key in rec
    assert rec["timings"]["fps"] > 0 and rec["timings"]["median_draw_ms"] > 0
    import imageio_ffmpeg
    frames = imageio_ffmpeg.read_frames(str(out / "render.mp4"))
    meta = next(frames)
    assert tuple(meta["size"]) == (64, 64) and sum(1 for _ in frames) == 3
    import imageio.v3 as iio
    img = iio.imread(out / "frame_0001.png")
    assert img.shape == (64, 64, 3)


def test_render_command_rejects_bad_sizes(tmp_path, capsys):
    from skinwrinkles.cli import main
    assert main(["render", "hand", "--out", str(tmp_path / "x"), "--size", "3"]) == 2
    assert "--size" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_gallery_topic_makes_figures_13_to_17(tmp_path):
    from skinwrinkles.gallery.render import make
    figs, tims = make(tmp_path, quick=True)
    keys = {f.key for f in figs}
    assert {"13", "14", "15a", "15b", "15c", "15d", "16a", "16b", "16c", "16d",
            "17a", "17b"} <= keys
    for f in figs:
        assert f.file and (tmp_path / f.file).stat().st_size > 0, f.key
    assert {t.unit for t in tims} == {"fps"} and len(tims) == 2
    assert all(t.value > 0 for t in tims)
    import imageio.v3 as iio
    a = iio.imread(tmp_path / "render/fig15a_hand_without_wrinkles.png").astype(int)
    b = iio.imread(tmp_path / "render/fig15b_hand_with_wrinkles.png").astype(int)
    assert np.abs(a - b).mean() > 0.5   # the wrinkles show


def test_multisampling_smooths_only_the_edges(rend):
    from scipy.ndimage import binary_dilation
    part, UV, h1, h2, az, el = bundled_hand()
    p = RenderParams(size=128, azimuth=az, elevation=el, bump_enabled=False)
    cam = OrbitCamera.from_params(p, part.V)
    a = render(rend, part.V, part.F, UV, params=p, cam=cam)
    b = render(rend, part.V, part.F, UV, params=dataclasses.replace(p, samples=4), cam=cam)
    assert b.shape == a.shape
    inside = skin_mask(a, p.background)
    edge = binary_dilation(inside, iterations=2) & binary_dilation(~inside, iterations=2)
    d = np.abs(a - b).max(-1)
    # inside, only pixels on triangle edges change a little (smooth shading)
    assert d[edge].mean() > 3 * max(d[inside & ~edge].mean(), 0.1)
    far = ~binary_dilation(inside, iterations=3)
    assert d[far].max() == 0      # the background away from the hand is untouched


@given(st.floats(-360, 360), st.floats(-89, 89), st.floats(1.0, 1e4), st.floats(-180, 180),
       st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3))
@settings(max_examples=60, deadline=None)
def test_orbit_camera_properties(az, el, dist, roll, target):
    cam = OrbitCamera(azimuth=az, elevation=el, distance=dist, roll=roll,
                      target=np.array(target), radius=dist / 4)
    M = cam.view_matrix()
    np.testing.assert_allclose(M[:3, :3] @ M[:3, :3].T, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(M[:3, :3]), 1.0, atol=1e-9)
    # the target lies straight ahead at the camera's distance, in the middle of the image
    t = M @ np.r_[target, 1.0]
    np.testing.assert_allclose(t[:3], [0, 0, -dist], atol=1e-6 * dist + 1e-9)
    clip = cam.projection_matrix(1.0) @ t
    assert abs(clip[2] / clip[3]) < 1.0          # between the near and far planes
    # the eye, seen from the target, has the camera's angles
    a2, e2 = OrbitCamera.angles_of(cam.eye() - cam.target)
    assert np.isclose(e2, el, atol=1e-6)
    if abs(el) < 89:
        assert np.isclose((a2 - az + 180) % 360 - 180, 0, atol=1e-6)


def test_backdrop_receives_the_parts_shadow(rend):
    part, UV, h1, h2, az, el = bundled_hand()
    base = dict(size=128, azimuth=az, elevation=el, bump_enabled=False, backdrop=True,
                light_dir=[0.75, 0.45, 0.5])
    cam = OrbitCamera.from_params(RenderParams(**base), part.V)
    alone = render(rend, part.V, part.F, UV, params=RenderParams(**dict(base, backdrop=False)),
                   cam=cam)
    hand = skin_mask(alone, RenderParams().background)
    lit = render(rend, part.V, part.F, UV, params=RenderParams(**base), cam=cam)
    shadowed = render(rend, part.V, part.F, UV, params=RenderParams(shadows=True, **base), cam=cam)
    wall = ~hand
    assert np.abs(lit[hand] - alone[hand]).max() <= 1      # the wall is behind the hand
    assert lit[wall].std(axis=0).max() < 3                   # a plain wall without shadows
    dark = (lit - shadowed).sum(-1)[wall]
    assert dark.min() >= -3 and 0.03 < (dark > 30).mean() < 0.6   # the hand's shadow on it


def test_render_settings_edit_the_scene_and_are_validated():
    from skinwrinkles.commands.render import apply_settings
    from skinwrinkles.core.errors import UsageError
    from skinwrinkles.scene import load_scene
    sc = load_scene("hand")
    s2 = apply_settings(sc, ["skin.melanin=0.8", "render.brdf=lafortune",
                             "large.wrinkles.0.depth=1.5"])
    assert s2.skin.melanin == 0.8 and s2.render.brdf == "lafortune"
    assert s2.large.wrinkles[0].depth == 1.5 and sc.skin.melanin != 0.8
    with pytest.raises(SceneError, match="render.brdf"):
        apply_settings(sc, ["render.brdf=cook"])
    with pytest.raises(SceneError, match="unknown key"):
        apply_settings(sc, ["skin.melanine=0.2"])
    with pytest.raises(UsageError):
        apply_settings(sc, ["large.wrinkles.999.depth=1"])
    with pytest.raises(UsageError):
        apply_settings(sc, ["melanin=0.2"])


@pytest.mark.parametrize("bump", [False, True])
@pytest.mark.parametrize("brdf", ["phong", "lafortune", "skin", "skin fast", "skin high"])
@pytest.mark.parametrize("shadows", [False, True])
@pytest.mark.parametrize("combine", ["sum", "min"])
def test_every_shader_variant_compiles_and_draws(rend, bump, brdf, shadows, combine):
    V, F, UV = grid(n=9, dome=10.0)
    rend.set_mesh(F, UV)
    rend.set_heights(stripes(32, period=8), stripes(32, axis=0, period=8), combine=combine)
    rend.update(V)
    brdf, _, quality = brdf.partition(" ")
    p = RenderParams(size=32, bump_enabled=bump, brdf=brdf, shadows=shadows, elevation=20,
                     quality=quality or "default")
    rend.draw(p, OrbitCamera.from_params(p, V), SkinColor())
    img = rend.read()
    assert skin_mask(img.astype(np.int16), p.background).mean() > 0.2


def test_superimposition_min_versus_sum(rend):
    V, F, UV = grid()
    p = RenderParams(size=96, elevation=20, bump=1.0)
    cam = OrbitCamera.from_params(p, V)
    h = stripes(128)

    def img(h1, h2, combine):
        rend.set_mesh(F, UV)
        rend.set_heights(h1, h2, combine=combine)
        rend.update(V)
        rend.draw(p, cam, SkinColor())
        return rend.read().astype(np.int16)
    flat = np.ones_like(h)
    # one flat field: both rules give the other field
    assert np.abs(img(h, flat, "min") - img(h, flat, "sum")).max() <= 1
    # the same furrows twice: the sum cuts twice as deep, the minimum as deep as one
    assert np.abs(img(h, h, "min") - img(h, flat, "sum")).max() <= 1
    assert mad(img(h, h, "sum"), img(h, flat, "sum")) > 0.5


def test_culling_hides_only_back_faces_of_closed_parts():
    # a closed box (hidden back faces) and, beside it, an open square (both sides seen)
    import trimesh
    from skinwrinkles.mesh.geometry import hidden_back_faces
    from skinwrinkles.render.renderer import RenderParams, Renderer
    from skinwrinkles.render.camera import OrbitCamera
    box = trimesh.creation.box((20.0, 20.0, 20.0))
    Vb, Fb = np.asarray(box.vertices), np.asarray(box.faces)
    Vs = np.array([[15.0, -10, 0], [35, -10, 0], [35, 10, 0], [15, 10, 0]])
    Fs = np.array([[0, 1, 2], [0, 2, 3]]) + len(Vb)
    V, F = np.r_[Vb, Vs], np.r_[Fb, Fs]
    hidden = hidden_back_faces(V, F)
    assert hidden[:len(Fb)].all() and not hidden[len(Fb):].any()
    assert not hidden_back_faces(V, F[:, ::-1])[:len(Fb)].any()      # wound inwards: no
    rend = Renderer(size=96)
    rend.set_mesh(F, np.zeros((len(V), 2)))
    images = {}
    for azimuth in (0.0, 180.0):                                      # the square from both sides
        for cull in ("off", "auto", "on"):
            for shadows in (False, True):                             # the light's pass too
                p = RenderParams(size=96, bump_enabled=False, azimuth=azimuth, cull=cull,
                                 shadows=shadows, shadow_size=256, backdrop=shadows)
                rend.update(V)
                rend.draw(p, OrbitCamera.from_params(p, V), None)
                images[azimuth, cull, shadows] = rend.read().astype(int)
        images[azimuth, "on"] = images[azimuth, "on", False]
    assert rend._n_hidden == len(Fb)
    for azimuth in (0.0, 180.0):
        assert np.array_equal(images[azimuth, "auto", False], images[azimuth, "off", False])
        # the light's pass culled too: the same depth wherever a front face covers, so
        # only a few texels along the shadows' edges move (15 pixels of 9216 here)
        moved = np.abs(images[azimuth, "auto", True] - images[azimuth, "off", True]).max(axis=2)
        assert (moved > 0).mean() < 0.005 and moved.max() <= 16
        # the shadows show (the box's on the wall): the shadow pass drew something
        assert np.abs(images[azimuth, "auto", True] - images[azimuth, "auto", False]).max() > 20
    images[180.0, "off"] = images[180.0, "off", False]
    # culling everything loses the square's back side seen from behind
    assert not np.array_equal(images[180.0, "on"], images[180.0, "off"])
