"""Rendering of wrinkled skin with moderngl (Section 8 of the paper).

One code path serves the interactive viewer (which passes its window's
context and framebuffer) and offscreen work (a standalone EGL context, Mesa's
llvmpipe here). What is drawn:

- the deformed mesh with the large-scale wrinkles already displaced into its
  vertices (the caller passes them to :meth:`Renderer.update` every frame);
- fine-scale wrinkles by bump mapping of the two height fields, each scaled
  per fragment by the amplitude modulation M(s_k, r) of its own interpolated
  shrinkage (Equations 4 and 5) and superimposed as
  ``1 - (M1 (1 - h1) + M2 (1 - h2))`` clipped to [0, 1]; the perturbed normal
  uses the surface gradients of u and v from screen-space derivatives, so no
  tangents need computing on the CPU while the mesh moves;
- skin colour of Equation 6 (:mod:`skinwrinkles.render.skin_color`) as ambient and
  diffuse reflectance;
- Phong shading, or the Lafortune BRDF ``f = rho_d/pi + sum_i (Cxy_i (u.v -
  u_z v_z) + Cz_i u_z v_z)^n_i`` with three skin lobes (see :data:`SKIN_LOBES`),
  or the skin model (``render.brdf = "skin"``, the default): crease darkening
  (the fine fields' cavity, baked per carving, and the displaced mesh's
  concavity per vertex and frame, see :func:`concavity`), a wrapped, red-tinted
  diffuse (light scattered in the dermis), two GGX specular lobes with
  Schlick's Fresnel, an image-based ambient light (order-2 spherical harmonics
  of an analytic studio sky, :func:`sky_sh`) and soft shadows, its cost set by
  ``render.quality`` (``fast``, ``default``, ``high``);
- an optional shadow map from the light (3 x 3 PCF, slope-scaled bias), an
  optional backdrop wall behind the part that receives its shadow (the
  paper's Figure 17 has "other objects and shadows"), and optional
  multisample anti-aliasing offscreen.

The light is fixed to the camera (``render.light_dir`` in camera space), so
orbiting keeps the part lit. Shaders are ``skinwrinkles/shaders/*.glsl``
package data (``mesh.vert.glsl``, ``skin.frag.glsl``, ``shadow.vert.glsl``,
``shadow.frag.glsl``) loaded with importlib.resources; ``skin.frag.glsl`` is
compiled once per combination of features (bump mapping, BRDF, quality, shadows), as a
software rasteriser runs both sides of a uniform branch.

Per frame only the vertex buffer (positions, normals, shrinkage) is written,
and for the skin model the occlusion per vertex; the height fields, their
gradients and (skin model) their cavities are uploaded once per carving.

Examples
--------
>>> r = Renderer(size=256)                                   # doctest: +SKIP
>>> r.set_mesh(F, UV); r.set_heights(h1, h2)                 # doctest: +SKIP
>>> r.update(V, N, s_fine)                                   # doctest: +SKIP
>>> r.draw(RenderParams(size=256), OrbitCamera().fit(V), SkinColor())  # doctest: +SKIP
>>> img = r.read()                     # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np
from numba import njit

from skinwrinkles.render.camera import OrbitCamera, look_at, orthographic
from skinwrinkles.core.errors import SceneError
from skinwrinkles.core.params import document_fields, param
from skinwrinkles.render.skin_color import SkinColor
from skinwrinkles.mesh.geometry import hidden_back_faces, split_seam, vertex_normals
from skinwrinkles.texture.uv import as_texture_space, uv_and_wrap

__all__ = ["RenderParams", "Renderer", "render_offscreen", "vertex_normals",
           "standalone_context", "SKIN_LOBES", "load_shader", "QUALITIES", "sky_sh",
           "concavity", "cavity_map", "mean_adjacency", "mean_edge2"]

# Lafortune lobes of human skin, per lobe [Cxy_r, Cxy_g, Cxy_b, Cz_r, Cz_g, Cz_b,
# n_r, n_g, n_b]. These are the three lobes (and, replaced here, the diffuse
# albedo 0.428, 0.301, 0.331) of the "skin" material of pbrt version 1 (Pharr
# and Humphreys, materials/skin.cpp; the same numbers appear in other renderers'
# pbrt importers): the only Lafortune fit of measured skin we found. pbrt's code
# does not name its source; it is taken to be Marschner et al.'s image-based
# measurement of human skin (the paper's reference [11]: "Image-based BRDF
# measurement including human skin", EGWR 1999), but we could not check that
# against Marschner's paper, so the attribution is unverified and the lobes are a
# parameter (``render.lafortune_lobes``). The diffuse term is the Equation 6
# colour, as the paper uses its skin colours as the diffuse reflectance. Lobe 0
# has Cz < 0 (a retro-reflective lobe at grazing angles), lobes 1 and 2 have
# Cxy < 0 < Cz, forward scattering (the sheen of skin at grazing angles).
SKIN_LOBES: list[list[float]] = [
    [-1.131747, -1.016939, -0.966018, -1.209182, -1.462488, -1.222419,
     6.421658, 3.699932, 3.524889],
    [-0.546570, -0.643533, -0.638934, 0.380123, 0.410559, 0.437367,
     3.685044, 4.266495, 4.539742],
    [-0.998888, -1.020153, -1.027479, 0.857998, 0.703913, 0.573625,
     64.208486, 63.919687, 43.809866],
]
MAX_LOBES = 4

#: ``render.quality`` of the skin model, cheapest first (the shader's QUALITY 0, 1, 2):
#: fast: one specular lobe, one shadow tap, the bump gradients from one mipmap
#: level; default: two lobes, trilinear gradients, 3 x 3 PCF; high: also a smoother
#: normal for the red channel, the exact Smith visibility, the sky following the
#: bumps to first order and a 16-tap Poisson-disk PCF (a wider penumbra).
QUALITIES = ("fast", "default", "high")


@document_fields
@dataclass
class RenderParams:
    """The ``[render]`` table: image size, bump mapping, BRDF, light and camera."""

    size: int = param(512, lo=16, hi=4096, doc="image width and height in pixels (paper: 512)")
    samples: int = param(0, choices=(0, 2, 4, 8),
                         doc="offscreen multisample anti-aliasing: samples per pixel (0 = off)")
    bump: float = param(0.4, lo=0.0, hi=50.0,
                        doc="bump strength: mm of relief between height 1 and height 0 "
                            "(the paper exaggerates it in Figure 15c/d)")
    bump_enabled: bool = param(True, doc="show the fine-scale wrinkles by bump mapping")
    brdf: str = param("skin", choices=("phong", "lafortune", "skin"),
                      doc="reflection model: Phong (the paper's), Lafortune with skin lobes, "
                          "or skin (crease darkening, two-lobe specular, scattering)")
    quality: str = param("default", choices=QUALITIES,
                         doc="cost of the skin model (brdf = skin): fast, default (at least "
                             "45 fps at 512 x 512 on llvmpipe for the hand) or high")
    skin_specular: float = param(1.0, lo=0.0, hi=10.0,
                                 doc="skin model: scales its two specular lobes")
    skin_roughness: list[float] = param([0.3, 0.6], lo=0.02, hi=1.0,
                                        doc="skin model: GGX roughness of the two specular "
                                            "lobes (the oily sheen and the broad one)")
    scatter: list[float] = param([0.5, 0.22, 0.12], lo=0.0, hi=1.0,
                                 doc="skin model: diffuse wrap per channel (RGB), light "
                                     "scattered past the terminator (the dermis: red widest)")
    cavity: float = param(0.55, lo=0.0, hi=1.0,
                          doc="skin model: darkening inside the fine furrows (0 = off)")
    cavity_depth: float = param(0.06, lo=1e-4, hi=10.0,
                                doc="skin model: furrow depth below its surroundings, mm, "
                                    "that gets the full cavity darkening")
    fold_shading: bool = param(True, doc="shade the large wrinkles by their slopes per pixel "
                                         "(a baked gradient map; off, and at quality fast: "
                                         "per vertex)")
    cull: str = param("auto", choices=("auto", "on", "off"),
                      doc="back-face culling: auto culls the parts whose back side no outside "
                          "view sees (closed up to small openings, wound outwards; "
                          "mesh.geometry.hidden_back_faces), on culls every triangle, off none")
    occlusion: float = param(0.6, lo=0.0, hi=1.0,
                             doc="skin model: ambient occlusion in concave places of the "
                                 "displaced mesh (the large wrinkles; 0 = off)")
    occlusion_radius: float = param(1.5, lo=0.0, hi=100.0,
                                    doc="skin model: mm; a crease of curvature 1 / radius "
                                        "is fully occluded")
    lafortune_lobes: list[list[float]] = param(
        SKIN_LOBES, doc="Lafortune lobes, each [Cxy r g b, Cz r g b, n r g b] "
                        "(default: the measured skin fit, see renderer.SKIN_LOBES)")
    lafortune_scale: float = param(1.0, lo=0.0, hi=10.0,
                                   doc="multiplies the Lafortune lobes (not the diffuse term)")
    specular: float = param(0.06, lo=0.0, hi=1.0, doc="Phong specular reflectance")
    shininess: float = param(24.0, lo=1.0, hi=1000.0, doc="Phong specular exponent")
    shadows: bool = param(False, doc="cast shadows with a shadow map (3 x 3 PCF)")
    shadow_size: int = param(1024, lo=64, hi=8192, doc="shadow map size in texels")
    backdrop: bool = param(False, doc="a plain wall behind the part, facing the camera, that "
                                      "receives its shadow (the paper's Figure 17)")
    backdrop_color: list[float] = param([0.55, 0.56, 0.60], lo=0.0, hi=1.0,
                                        doc="colour of the backdrop (RGB)")
    light_dir: list[float] = param([0.35, 0.55, 0.75], lo=-1.0, hi=1.0,
                                   doc="direction towards the light in camera space "
                                       "(x right, y up, z towards the viewer)")
    light_intensity: float = param(0.85, lo=0.0, hi=10.0, doc="light intensity")
    ambient: float = param(0.22, lo=0.0, hi=1.0, doc="ambient light (times the skin colour)")
    background: list[float] = param([0.10, 0.10, 0.12], lo=0.0, hi=1.0,
                                    doc="background colour (RGB)")
    azimuth: float = param(0.0, lo=-360.0, hi=360.0,
                           doc="camera azimuth in degrees about y (0 looks along -z)")
    elevation: float = param(0.0, lo=-89.9, hi=89.9, doc="camera elevation in degrees")
    roll: float = param(0.0, lo=-360.0, hi=360.0,
                        doc="camera roll in degrees about the viewing axis (counter-clockwise)")
    distance: float = param(0.0, lo=0.0, doc="camera distance in mm (0 fits the bounding sphere)")
    fov: float = param(30.0, lo=1.0, hi=120.0, doc="vertical field of view in degrees")
    target: list[float] = param([], doc="point looked at, mm (empty: the bounding-box centre)")
    margin: float = param(1.05, lo=0.1, hi=10.0,
                          doc="auto-fit margin: >1 leaves room around the bounding sphere")

    def validate(self) -> None:
        """Check the values together (what a range per field cannot say).

        Raises
        ------
        ValueError
            Naming the first bad field and what it must be.
        """
        if len(self.light_dir) != 3 or not any(abs(x) > 1e-9 for x in self.light_dir):
            raise ValueError("render.light_dir must be 3 numbers, not all zero")
        if len(self.background) != 3:
            raise ValueError("render.background must be 3 numbers (red, green, blue)")
        if len(self.backdrop_color) != 3:
            raise ValueError("render.backdrop_color must be 3 numbers (red, green, blue)")
        if len(self.skin_roughness) != 2:
            raise ValueError("render.skin_roughness must be 2 numbers (the two lobes)")
        if len(self.scatter) != 3:
            raise ValueError("render.scatter must be 3 numbers (red, green, blue)")
        if len(self.target) not in (0, 3):
            raise ValueError("render.target must be empty or 3 numbers (mm)")
        if len(self.lafortune_lobes) > MAX_LOBES:
            raise ValueError(f"render.lafortune_lobes: at most {MAX_LOBES} lobes")
        for i, lobe in enumerate(self.lafortune_lobes):
            if len(lobe) != 9:
                raise ValueError(f"render.lafortune_lobes[{i}] must have 9 numbers "
                                 "(Cxy r g b, Cz r g b, n r g b)")
            if any(n <= 0 for n in lobe[6:]):
                raise ValueError(f"render.lafortune_lobes[{i}]: exponents must be > 0")


_CTX = None


def standalone_context():
    """The process's headless moderngl context (EGL), created on first use.

    Returns
    -------
    moderngl.Context
        Shared by every Renderer of the process.
    """
    global _CTX
    if _CTX is None:
        import moderngl
        try:
            _CTX = moderngl.create_standalone_context(backend="egl")
        except Exception as e:  # no EGL: fall back to the platform default
            try:
                _CTX = moderngl.create_standalone_context()
            except Exception:
                from skinwrinkles.core.errors import ResourceError
                raise ResourceError(f"cannot create an OpenGL context ({e})",
                                    fix="install Mesa's EGL (libegl1, libgl1-mesa-dri) "
                                        "or run with a display") from None
    return _CTX


def load_shader(name: str) -> str:
    """The text of ``skinwrinkles/shaders/<name>``.

    Parameters
    ----------
    name : str
        File name in the shaders folder (e.g. ``"skin.glsl"``).

    Returns
    -------
    str
        The GLSL source.
    """
    return (resources.files("skinwrinkles.render") / "shaders" / name).read_text()


def _gl(m: np.ndarray) -> bytes:
    """A (4, 4) matrix as GL column-major float32 bytes."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()


def _split_seam(F: np.ndarray, UV: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Duplicate vertices of triangles that cross the u seam of a cylindrical map.

    The seam rule (:func:`skinwrinkles.mesh.geometry.split_seam`): each corner
    that the rule moves by whole turns gets a copy of its vertex with u moved
    so, and the texture (GL_REPEAT in u) is interpolated the short way round.

    Returns
    -------
    F2 : (m, 3) int32, UV2 : (n2, 2) float32, vmap : (n2,) int64 source vertex of each.
    """
    F2, UV2, vmap = split_seam(F, UV, True)
    return F2.astype(np.int32), UV2.astype(np.float32), vmap


# the studio sky of the skin model, camera space (y up, z towards the viewer): a
# bright, slightly cool zenith, a warm horizon, a dim warm floor (light bounced
# off the ground) and a soft frontal fill, as radiance per direction
_SKY_ZENITH = np.array([0.86, 0.93, 1.06])
_SKY_HORIZON = np.array([1.0, 0.96, 0.92])
_SKY_GROUND = np.array([0.42, 0.36, 0.33])
_SKY_FILL = np.array([0.35, 0.34, 0.33])


def _sh_basis(d: np.ndarray) -> np.ndarray:
    """The 9 real spherical harmonics up to order 2 at unit directions d (k, 3)."""
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    return np.stack([np.full_like(x, 0.282095), 0.488603 * y, 0.488603 * z, 0.488603 * x,
                     1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3 * z * z - 1),
                     1.092548 * x * z, 0.546274 * (x * x - y * y)], axis=1)


def sky_sh(samples: int = 4096) -> np.ndarray:
    """Irradiance of the skin model's ambient sky as order-2 spherical harmonics.

    The sky is analytic (no image file): a zenith, a horizon and a dim floor
    blended by the direction's height, plus a soft fill from the viewer's side,
    in camera space (y up, z towards the viewer), as the light is. Its radiance
    is projected on the 9 real spherical harmonics (a Fibonacci sphere of
    ``samples`` directions) and convolved with the cosine lobe (Ramamoorthi and
    Hanrahan 2001), scaled so that the mean irradiance over all normals is 1:
    ``render.ambient`` keeps its meaning.

    Parameters
    ----------
    samples : int
        Directions for the projection.

    Returns
    -------
    (9, 3) float32 ndarray
        Coefficients ``c`` such that irradiance / pi at unit normal n is
        ``c0 + c1 n_y + c2 n_z + c3 n_x + c4 n_x n_y + c5 n_y n_z + c6 (3 n_z^2 - 1)
        + c7 n_x n_z + c8 (n_x^2 - n_y^2)`` (RGB).

    Examples
    --------
    >>> c = sky_sh()
    >>> c.shape, round(float(c[0].mean()), 3)
    ((9, 3), 1.0)
    """
    k = np.arange(samples) + 0.5
    zc = 1.0 - 2.0 * k / samples
    phi = np.pi * (1.0 + 5 ** 0.5) * k
    rc = np.sqrt(1.0 - zc * zc)
    d = np.c_[rc * np.cos(phi), zc, rc * np.sin(phi)]       # y from zc: up
    up = d[:, 1:2]
    t = np.clip(up, 0.0, 1.0)
    sky = (1 - t) * _SKY_HORIZON + t * _SKY_ZENITH
    g = np.clip(-up / 0.25, 0.0, 1.0)                           # a soft horizon line
    rad = (1 - g) * sky + g * _SKY_GROUND + np.clip(d[:, 2:3], 0.0, 1.0) ** 2 * _SKY_FILL
    Y = _sh_basis(d)
    L = Y.T @ rad * (4 * np.pi / samples)                      # (9, 3)
    band = np.array([np.pi, *[2 * np.pi / 3] * 3, *[np.pi / 4] * 5])
    const = np.array([0.282095, 0.488603, 0.488603, 0.488603, 1.092548, 1.092548,
                      0.315392, 1.092548, 0.546274])
    c = L * (band * const / np.pi)[:, None]
    return (c / c[0].mean()).astype(np.float32)


def mean_adjacency(F: np.ndarray, n: int):
    """Row-normalised vertex adjacency (each row averages a vertex's neighbours).

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.
    n : int
        Number of vertices.

    Returns
    -------
    scipy.sparse.csr_matrix
        (n, n); a vertex in no triangle has an empty row.
    """
    import scipy.sparse as sp
    F = np.asarray(F, dtype=np.int64)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2], F[:, 1], F[:, 2], F[:, 0]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0], F[:, 0], F[:, 1], F[:, 2]])
    A = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    A.data[:] = 1.0                                            # shared edges count once
    deg = np.asarray(A.sum(axis=1)).ravel()
    return sp.diags(1.0 / np.maximum(deg, 1.0)) @ A


def concavity(V: np.ndarray, F: np.ndarray | None = None, N: np.ndarray | None = None,
              radius: float = 1.5, adjacency: Any = None,
              edge2: np.ndarray | None = None) -> np.ndarray:
    """How concave the mesh is at each vertex, for the skin model's occlusion.

    The mean curvature is estimated from the umbrella Laplacian along the
    normal, ``k = 2 (mean of the neighbours - v) . n / (mean squared edge
    length)`` (1/mm, > 0 in a groove), averaged once over the one-ring, and
    mapped to ``clip(k * radius, 0, 1)``: a groove of the large wrinkles, whose
    floor curves by about 2 depth / width^2, reads as occluded; convex skin
    and flat skin do not. Computed from the displaced mesh every frame, it
    follows the wrinkles' modulation M(s).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm (the large wrinkles displaced).
    F : (m, 3) int ndarray, optional
        Triangles (needed unless ``adjacency`` is given).
    N : (n, 3) float ndarray, optional
        Unit outward normals (default: from ``V`` and ``F``).
    radius : float
        mm; a crease of curvature 1 / radius is fully occluded.
    adjacency : scipy.sparse matrix, optional
        :func:`mean_adjacency` of ``F`` (cached by the renderer).
    edge2 : (n,) float ndarray, optional
        Mean squared length of each vertex's edges, mm^2 (default: from ``V``;
        the renderer keeps the first frame's, as skin stretches little).

    Returns
    -------
    (n,) float32 ndarray
        In [0, 1].

    Examples
    --------
    >>> import numpy as np
    >>> u, v = np.meshgrid(np.linspace(-5, 5, 21), np.linspace(-5, 5, 21))
    >>> V = np.c_[u.ravel(), v.ravel(), -np.exp(-u.ravel() ** 2)]     # a groove along v
    >>> idx = np.arange(441).reshape(21, 21)
    >>> F = np.r_[np.c_[idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()],
    ...           np.c_[idx[:-1, :-1].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()]]
    >>> c = concavity(V, F, np.tile([0.0, 0.0, 1.0], (441, 1)))
    >>> bool(c[idx[10, 10]] > 0.5), float(c[idx[10, 0]])
    (True, 0.0)
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    if adjacency is None:
        if F is None:
            raise ValueError("concavity needs F or adjacency")
        adjacency = mean_adjacency(F, len(V))
    if N is None:
        N = vertex_normals(V, F)
    N = np.ascontiguousarray(N, dtype=np.float64)
    h2 = mean_edge2(V, adjacency) if edge2 is None else np.asarray(edge2, dtype=np.float64)
    A = adjacency.tocsr()
    out = np.empty(len(V), dtype=np.float32)
    _concavity_csr(A.indptr, A.indices, V, N, np.ascontiguousarray(h2), float(radius), out)
    return out


@njit(cache=True)
def _concavity_csr(indptr, indices, V, N, h2, radius, out):  # pragma: no cover - numba
    """concavity's loop: the umbrella Laplacian along the normal over the mean squared
    edge length, averaged once with the one-ring, times radius, clipped to [0, 1]
    (one pass over the neighbours, no temporaries: it runs every frame)."""
    n = len(indptr) - 1
    k = np.zeros(n)
    for i in range(n):
        a, b = indptr[i], indptr[i + 1]
        if b == a or h2[i] <= 1e-12:
            continue
        mx = my = mz = 0.0
        for t in range(a, b):
            j = indices[t]
            mx += V[j, 0]
            my += V[j, 1]
            mz += V[j, 2]
        w = 1.0 / (b - a)
        lap = ((mx * w - V[i, 0]) * N[i, 0] + (my * w - V[i, 1]) * N[i, 1]
               + (mz * w - V[i, 2]) * N[i, 2])
        k[i] = 2.0 * lap / h2[i]
    for i in range(n):
        a, b = indptr[i], indptr[i + 1]
        m = 0.0
        for t in range(a, b):
            m += k[indices[t]]
        if b > a:
            m /= b - a
        c = 0.5 * (k[i] + m) * radius
        out[i] = 0.0 if c < 0.0 else (1.0 if c > 1.0 else c)


def mean_edge2(V: np.ndarray, adjacency: Any, M: np.ndarray | None = None) -> np.ndarray:
    """Mean squared length of each vertex's edges, mm^2.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    adjacency : scipy.sparse matrix
        :func:`mean_adjacency` of the triangles.
    M : (n, 3) float ndarray, optional
        ``adjacency @ V`` if already computed.

    Returns
    -------
    (n,) float64 ndarray
        ``mean_j |v_j - v|^2`` over the neighbours j (0 for a lone vertex).
    """
    V = np.asarray(V, dtype=np.float64)
    M = adjacency @ V if M is None else M
    q = np.einsum("ij,ij->i", V, V)
    deg = np.asarray(adjacency.sum(axis=1)).ravel()
    return np.maximum(adjacency @ q - 2.0 * np.einsum("ij,ij->i", V, M) + q * deg, 0.0)


def cavity_map(h: np.ndarray, wrap_u: bool = False, sigma: float | None = None) -> np.ndarray:
    """Cavity of a height field: how far each texel lies below its blurred surroundings.

    Parameters
    ----------
    h : (S, S) float ndarray
        Height image, 1 = skin, lower = furrow (columns are u).
    wrap_u : bool
        u is periodic (a cylindrical map): the blur wraps round in u.
    sigma : float, optional
        Gaussian blur in texels (default ``S / 128``, at least 1: a few furrow widths).

    Returns
    -------
    (S, S) float32 ndarray
        ``max(blur(h) - h, 0)``, height units (times ``render.bump`` gives mm).

    Examples
    --------
    >>> import numpy as np
    >>> h = np.ones((64, 64)); h[:, 30:33] = 0.5
    >>> c = cavity_map(h, sigma=4.0)
    >>> bool(c[10, 31] > 0.2), float(c[10, 5])
    (True, 0.0)
    """
    from scipy.ndimage import gaussian_filter
    h = np.asarray(h, dtype=np.float64)
    if sigma is None:
        sigma = max(1.0, max(h.shape) / 128.0)
    blur = gaussian_filter(h, sigma, mode=("nearest", "wrap" if wrap_u else "nearest"))
    c = blur - h
    return np.where(c > 1e-6, c, 0.0).astype(np.float32)   # no rounding noise on flat skin


def _cache_order(F: np.ndarray, n: int) -> np.ndarray:
    """The triangles reordered for the post-transform vertex cache (meshoptimizer,
    Forsyth-like): llvmpipe shades a vertex once per batch it falls in, so a mesh in
    the order its refinement left it has its vertices shaded and fetched several
    times. The set of triangles and their windings are unchanged."""
    try:
        import meshoptimizer
    except ImportError:   # pragma: no cover - a dependency; the order only costs time
        return F
    if len(F) == 0:
        return F
    idx = np.ascontiguousarray(F, dtype=np.uint32).ravel()
    out = np.empty_like(idx)
    meshoptimizer.optimize_vertex_cache(out, idx, len(idx), int(n))
    return out.reshape(-1, 3).astype(np.int32)


class Renderer:
    """Draws one wrinkled body part; keeps per-frame GPU uploads to one buffer write.

    Parameters
    ----------
    ctx : moderngl.Context, optional
        The viewer passes its window's context; None creates (or reuses) a
        standalone EGL context for offscreen rendering.
    size : int
        Size of the offscreen framebuffer (square), pixels.

    Attributes
    ----------
    show_modulation : bool
        When True, :meth:`draw` writes the fine fields' modulation instead of the
        shading: red = M(s1), green = M(s2) (Equation 5 of s / s_full, as the
        shader computes it per fragment), for checking the GL path against
        :func:`skinwrinkles.dynamics.modulation.modulation`. Default False.

    Notes
    -----
    Call order: :meth:`set_mesh` once per topology, :meth:`set_heights` when
    the fine-scale height fields change, :meth:`update` every frame with the
    deformed (and large-wrinkle displaced) vertices, then :meth:`draw` and, for
    offscreen work, :meth:`read`.
    """

    def __init__(self, ctx: Any = None, size: int = 512) -> None:
        import moderngl
        self._mgl = moderngl
        self.ctx = ctx if ctx is not None else standalone_context()
        self.size = int(size)
        self._programs: dict[tuple, Any] = {}   # feature switches -> program
        self.show_modulation = False
        self._vaos: dict[tuple, Any] = {}
        self.prog = self._program(True, False, "phong", False, 3)
        self.shadow_prog = self.ctx.program(vertex_shader=load_shader("shadow.vert.glsl"),
                                            fragment_shader=load_shader("shadow.frag.glsl"))
        self.fbo = None
        self._msaa_fbo = None
        self._bd_vbo = self._bd_ibo = None     # the backdrop quad
        self._bd_vaos: dict[int, Any] = {}
        self._make_fbo(self.size)
        self._shadow_tex = None
        self._shadow_fbo = None
        self._make_shadow(16)
        self.heights = self.height_grad = None
        self.wrap_u = False
        self.set_heights(np.ones((1, 1)))
        self.vao = self.shadow_vao = None
        self._vbo = self._uvbo = self._ibo = self._aobo = None
        self._foldbo = None                    # per vertex: the folds' amplitude
        self._normals = None                   # GL order: (frame's, undisplaced) normals
        self._vbo_base = False                 # the buffer holds the undisplaced normals
        self.fold_tex = None                   # the folds' gradient map (set_folds)
        self._fold_live = False                # the last update brought fold data
        self._adj = self._edge2 = None         # mean adjacency, edge lengths (lazy)
        self._src: tuple | None = None         # this frame's V, N (for the occlusion)
        self._ao_key: tuple | None = None      # (frame, radius) the occlusion was made for
        self._ao: np.ndarray | None = None     # per source vertex, [0, 1]
        self._amb_key: tuple | None = None     # what the ambient buffer was made for
        self._frame = 0
        self._sky = sky_sh()
        self._vmap: np.ndarray | None = None
        self._n_src = 0
        self._data: np.ndarray | None = None
        self._bounds: tuple[np.ndarray, float] | None = None

    # ---------------------------------------------------------------- setup
    def _program(self, bump: bool, combine_min: bool, brdf: str, shadows: bool,
                 n_lobes: int, quality: int = 1, folds: bool = False):
        """The skin program compiled with these features (cached); ``brdf`` is
        ``"phong"``, ``"lafortune"`` or ``"skin"``, ``quality`` 0, 1 or 2 (skin only)."""
        quality = int(quality) if brdf == "skin" else 1
        show_m = bool(self.show_modulation)
        folds = bool(folds)
        key = (bump, combine_min, brdf, shadows, n_lobes, quality, show_m, folds)
        if key not in self._programs:
            defs = [name for name, on in (("BUMP", bump), ("COMBINE_MIN", combine_min),
                                          ("LAFORTUNE", brdf == "lafortune"),
                                          ("SKIN", brdf == "skin"), ("SHADOWS", shadows),
                                          ("SHOW_MODULATION", show_m),
                                          ("FOLDS", folds)) if on]
            head = ("".join(f"#define {d}\n" for d in defs) + f"#define N_LOBES {n_lobes}\n"
                    + f"#define QUALITY {quality}\n")
            def with_defines(src: str) -> str:
                first, rest = src.split("\n", 1)   # defines go after #version
                return first + "\n" + head + rest
            self._programs[key] = self.ctx.program(
                vertex_shader=with_defines(load_shader("mesh.vert.glsl")),
                fragment_shader=with_defines(load_shader("skin.frag.glsl")))
        return self._programs[key]

    def _vao(self, prog):
        key = id(prog)
        if key not in self._vaos:
            # attributes a variant does not use are optimised away: skip their bytes
            fmt, names = [], []
            for name, n in (("in_position", 3), ("in_normal", 3), ("in_shrink", 2)):
                if name in prog:
                    fmt.append(f"{n}f")
                    names.append(name)
                else:
                    fmt.append(f"{4 * n}x")
            content = [(self._vbo, " ".join(fmt), *names)]
            if "in_uv" in prog:
                content.append((self._uvbo, "2f", "in_uv"))
            if "in_ao" in prog:
                content.append((self._aobo, "1f", "in_ao"))
            if "in_fold" in prog:
                content.append((self._foldbo, "1f", "in_fold"))
            self._vaos[key] = self.ctx.vertex_array(prog, content, index_buffer=self._ibo,
                                                    index_element_size=4)
        return self._vaos[key]

    def _make_fbo(self, size: int, samples: int = 0) -> None:
        for f in (self.fbo, getattr(self, "_msaa_fbo", None)):
            if f is not None:
                f.release()
        self._check_limits(int(size), int(samples))
        self.size = int(size)
        self.samples = int(samples)
        sz = (self.size, self.size)
        self.fbo = self.ctx.framebuffer(color_attachments=[self.ctx.renderbuffer(sz, 4)],
                                        depth_attachment=self.ctx.depth_renderbuffer(sz))
        # multisampled target, resolved into self.fbo after each draw
        self._msaa_fbo = None if self.samples <= 1 else self.ctx.framebuffer(
            color_attachments=[self.ctx.renderbuffer(sz, 4, samples=self.samples)],
            depth_attachment=self.ctx.depth_renderbuffer(sz, samples=self.samples))

    def _check_limits(self, size: int, samples: int = 0, shadow: int = 0) -> None:
        """Refuse, naming the scene key, what this GL driver cannot do (llvmpipe: 4 samples)."""
        info = getattr(self.ctx, "info", {}) or {}
        name = info.get("GL_RENDERER", "this GL driver")
        for value, limit, key in ((samples, "GL_MAX_SAMPLES", "render.samples"),
                                  (size, "GL_MAX_RENDERBUFFER_SIZE", "render.size"),
                                  (shadow, "GL_MAX_TEXTURE_SIZE", "render.shadow_size")):
            top = int(info.get(limit, 0) or 0)
            if value > 1 and top and value > top:
                raise SceneError(f"{key} = {value}: the GL driver ({name}) allows at most {top}",
                                 place=key, fix=f"set {key} to {top} or less"
                                 + (" (0 turns multisampling off)" if "samples" in key else ""))

    def _make_shadow(self, size: int) -> None:
        if self._shadow_tex is not None and self._shadow_tex.size == (size, size):
            return
        self._check_limits(0, 0, size)
        if self._shadow_fbo is not None:
            self._shadow_fbo.release()
            self._shadow_tex.release()
        tex = self.ctx.depth_texture((size, size))
        tex.compare_func = "<="
        tex.repeat_x = tex.repeat_y = False
        tex.filter = (self._mgl.LINEAR, self._mgl.LINEAR)  # hardware 2 x 2 PCF per tap
        self._shadow_tex = tex
        self._shadow_fbo = self.ctx.framebuffer(depth_attachment=tex)

    def set_mesh(self, F: np.ndarray, UV: np.ndarray | None, wrap_u: bool | None = None) -> None:
        """Set the triangles and texture coordinates (static for an animation).

        Parameters
        ----------
        F : (m, 3) int
            Triangles, indices into the vertices given to :meth:`update`.
        UV : (n, 2) float, TextureSpace or None
            Texture coordinates in [0, 1]^2, v up. None: no bump mapping (zeros).
        wrap_u : bool, optional
            The map is cylindrical: u wraps (GL_REPEAT) and seam triangles are
            split (default False, or the TextureSpace's).
        """
        UV, wrap_u = uv_and_wrap(UV, wrap_u)
        F = np.asarray(F, dtype=np.int64)
        n = int(F.max()) + 1 if len(F) else 0
        if UV is None:
            UV = np.zeros((n, 2))
        UV = np.asarray(UV, dtype=np.float64)
        n = max(n, len(UV))
        if wrap_u:
            F2, UV2, vmap = _split_seam(F, UV)
        else:
            F2, UV2, vmap = F.astype(np.int32), UV.astype(np.float32), np.arange(len(UV))
        F2 = _cache_order(F2, len(UV2))
        for b in (self._vbo, self._uvbo, self._ibo, self._aobo, self._foldbo, self.shadow_vao,
                  *self._vaos.values()):
            if b is not None:
                b.release()
        self._vaos = {}
        self._fold_live = False
        self._adj, self._src, self._ao_key, self._amb_key = None, None, None, None
        self.wrap_u = bool(wrap_u)
        self._n_src = len(UV)
        self._vmap = None if len(vmap) == len(UV) else vmap
        # the triangles are split at the first update (which has the positions):
        # those whose back side is hidden first, drawn with back-face culling
        self._F2, self._vsrc, self._n_hidden = F2, np.asarray(vmap), None
        self._data = np.zeros((len(UV2), 8), dtype=np.float32)
        self._vbo = self.ctx.buffer(reserve=self._data.nbytes, dynamic=True)
        self._uvbo = self.ctx.buffer(np.ascontiguousarray(UV2, dtype=np.float32).tobytes())
        self._ibo = self.ctx.buffer(np.ascontiguousarray(F2, dtype=np.int32).tobytes())
        self._aobo = self.ctx.buffer(np.zeros(len(UV2), dtype=np.float32).tobytes(),
                                     dynamic=True)
        self._foldbo = self.ctx.buffer(reserve=len(UV2) * 4, dynamic=True)
        self.n_triangles = len(F2)
        self.vao = self._vao(self.prog)
        self.shadow_vao = self.ctx.vertex_array(
            self.shadow_prog, [(self._vbo, "3f 20x", "in_position")],
            index_buffer=self._ibo, index_element_size=4)
        self._F = F
        if self.heights.repeat_x != self.wrap_u:
            self._upload_heights()  # the u gradients wrap too

    def set_folds(self, grad: np.ndarray | None) -> None:
        """Upload the large wrinkles' gradient map, or None to go without.

        With it, and fold data given to :meth:`update`, each fragment's normal is
        the undisplaced one tilted by the folds' slope there (``n - M (g_u grad u +
        g_v grad v)``), so the shading follows the folds between the vertices, not
        the facets of the displaced mesh.

        Parameters
        ----------
        grad : (S, S, 2) float ndarray or None
            dD/du, dD/dv at unit amplitude, mm per texture unit, row 0 at v = 1
            (:func:`skinwrinkles.wrinkles.large_scale.fold_map`).
        """
        if self.fold_tex is not None:
            self.fold_tex.release()
            self.fold_tex = None
        if grad is None:
            return
        g = np.asarray(grad, dtype=np.float32)
        if g.ndim != 3 or g.shape[2] != 2:
            raise ValueError(f"the fold map must be (S, S, 2), got {g.shape}")
        H, W = g.shape[:2]
        # 8 bits per slope, scaled to the largest (llvmpipe filters 8-bit texels in
        # integers, at a fraction of a float texture's cost), one mipmap level
        self.fold_scale = float(max(np.abs(g).max(), 1e-12))
        g8 = np.clip(128.0 + np.rint(g[::-1] / self.fold_scale * 127.0), 1, 255)   # 128: 0
        tex = self.ctx.texture((W, H), 2, np.ascontiguousarray(g8, dtype=np.uint8).tobytes(),
                               dtype="f1")
        tex.repeat_x = self.wrap_u
        tex.repeat_y = False
        tex.build_mipmaps()
        tex.filter = (self._mgl.LINEAR_MIPMAP_NEAREST, self._mgl.LINEAR)
        self.fold_tex = tex

    def set_heights(self, h1: np.ndarray, h2: np.ndarray | None = None, r: float = 0.5,
                    combine: str = "sum", s_full=1.0) -> None:
        """Upload the two fine-scale height fields (once; modulation is per fragment).

        Parameters
        ----------
        h1, h2 : (S, S) float in [0, 1]
            Height images, 1 = skin, lower = furrow; row 0 at v = 1. ``h2``
            None means a flat second field.
        r : float
            The fine-scale parameter r of M(s) (paper: 0.5).
        combine : {"sum", "min"}
            How the modulated fields are superimposed, as
            :func:`skinwrinkles.wrinkles.furrows.superimpose`.
        s_full : float or sequence of 2 floats in (0, 1]
            Each fine field's ``s_full``, the shrinkage at which its wrinkles reach
            full height (M is Equation 5 of s / s_full, as
            :func:`skinwrinkles.dynamics.modulation.modulation`); 1, the default,
            is the paper's reading. One number serves both fields; a missing
            second one is 1.
        """
        sf = np.asarray(s_full, dtype=np.float64).reshape(-1)
        sf = np.r_[sf, sf] if sf.size == 1 else np.r_[sf[:2], np.ones(2)][:2]
        if not np.all((sf > 0.0) & (sf <= 1.0)):
            raise ValueError(f"s_full must lie in (0, 1], got {sf.tolist()}")
        h1 = np.asarray(h1, dtype=np.float32)
        h2 = np.ones_like(h1) if h2 is None else np.asarray(h2, dtype=np.float32)
        if h1.shape != h2.shape or h1.ndim != 2:
            raise ValueError(f"height fields must be two equal 2-D images, got "
                             f"{h1.shape} and {h2.shape}")
        if combine not in ("sum", "min"):
            raise ValueError(f"combine must be 'sum' or 'min', got {combine!r}")
        self._h = (h1, h2)
        self.fine_r = float(r)
        self.fine_s_full = (float(sf[0]), float(sf[1]))
        self.combine = combine
        self._upload_heights()

    def _upload_heights(self) -> None:
        h1, h2 = self._h
        wrap = getattr(self, "wrap_u", False)
        for t in (getattr(self, "heights", None), getattr(self, "height_grad", None),
                  getattr(self, "heights8", None)):
            if t is not None:
                t.release()
        H, W = h1.shape
        grads = []
        for h in (h1, h2):
            # per unit of u and v; columns are u, rows run down in v
            if wrap:
                du = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) * (0.5 * W)
            else:
                du = np.gradient(h, axis=1) * W if W > 1 else np.zeros_like(h)
            dv = -np.gradient(h, axis=0) * H if H > 1 else np.zeros_like(h)
            grads += [du, dv]
        # GL's first row is v = 0: flip the image rows (row 0 is v = 1)
        hdata = np.ascontiguousarray(np.stack([h1, h2], axis=-1)[::-1], dtype=np.float32)
        gdata = np.ascontiguousarray(np.stack(grads, axis=-1)[::-1], dtype=np.float32)
        # the skin model's: heights and each field's cavity (crease darkening) in b
        # and a, 8 bits (they gate the clip and darken; the normals come from the
        # float gradients), which llvmpipe filters in integers, at a fraction of the cost
        cav = [cavity_map(h, wrap) if H > 1 and W > 1 else np.zeros_like(h) for h in (h1, h2)]
        h8 = np.stack([h1, h2, *cav], axis=-1)[::-1]
        h8 = np.ascontiguousarray(np.clip(np.rint(h8 * 255.0), 0, 255), dtype=np.uint8)
        texs = []
        for comps, data, dtype in ((2, hdata, "f4"), (4, gdata, "f4"), (4, h8, "f1")):
            tex = self.ctx.texture((W, H), comps, data.tobytes(), dtype=dtype)
            tex.repeat_x = wrap
            tex.repeat_y = False
            tex.build_mipmaps()
            tex.filter = (self._mgl.LINEAR_MIPMAP_LINEAR, self._mgl.LINEAR)
            texs.append(tex)
        self.heights, self.height_grad, self.heights8 = texs
        self.tex_size = float(max(H, W))

    def _split_hidden(self, V: np.ndarray) -> None:
        """Reorder the index buffer: the triangles of :func:`hidden_back_faces` first
        (each group keeping its vertex-cache order), counted in ``_n_hidden``."""
        F2 = self._F2
        if len(F2) == 0 or len(self._F) == 0:
            self._n_hidden = 0
            return
        ok_v = np.zeros(self._n_src, bool)
        ok_v[self._F[hidden_back_faces(V, self._F)].ravel()] = True
        hidden = ok_v[self._vsrc[F2[:, 0]]]
        self._n_hidden = int(hidden.sum())
        if 0 < self._n_hidden < len(F2):
            self._ibo.write(np.ascontiguousarray(np.r_[F2[hidden], F2[~hidden]],
                                                 dtype=np.int32).tobytes())

    def update(self, V: np.ndarray, N: np.ndarray | None = None,
               s_fine: np.ndarray | None = None, fold=None) -> None:
        """Write this frame's vertices (the only per-frame upload).

        Parameters
        ----------
        V : (n, 3) float
            Deformed vertex positions with the large wrinkles displaced, mm.
        N : (n, 3) float, optional
            Vertex normals; computed from ``V`` when None.
        s_fine : (n, 2) or (k, n) float, optional
            Shrinkage of fine field 1 and 2 per vertex (Equation 4); zeros when
            None. ``FrameState.s_fine`` (k, n) with k = 1 or 2 fields is accepted
            as it is; a missing second field gets 0.
        fold : ((n, 3), (n,)) float ndarrays, optional
            The undisplaced normals and the large wrinkles' amplitude per vertex
            (``FrameState.fold``), for the per-fragment fold shading of
            :meth:`set_folds`; None: the vertex normals ``N`` as they are.
        """
        if self._data is None:
            raise RuntimeError("call set_mesh before update")
        V = np.asarray(V)
        if len(V) != self._n_src:
            raise ValueError(f"update: {len(V)} vertices, the mesh has {self._n_src}")
        if self._n_hidden is None:
            self._split_hidden(V)
        if N is None:
            N = vertex_normals(V, self._F)
            N[~N.any(axis=1)] = (0.0, 0.0, 1.0)    # vertices in no (proper) triangle
        if s_fine is not None:
            s_fine = np.asarray(s_fine)
            if s_fine.ndim == 1:
                s_fine = s_fine[:, None]
            if s_fine.shape[0] != len(V) or (s_fine.shape[1] > 2 and s_fine.shape[0] <= 2):
                s_fine = s_fine.T                  # (k, n) as FrameState gives it
            if s_fine.shape[1] == 1:
                s_fine = np.c_[s_fine, np.zeros(len(V))]
            s_fine = s_fine[:, :2]
        src = (V, N, s_fine)
        if self._vmap is not None:
            src = tuple(None if a is None else np.asarray(a)[self._vmap] for a in src)
        d = self._data
        d[:, 0:3] = src[0]
        d[:, 3:6] = src[1]
        if src[2] is None:
            d[:, 6:8] = 0.0
        else:
            d[:, 6:8] = src[2]
        self._vbo.write(d)
        self._vbo_base = False
        self._normals = None
        self._fold_live = fold is not None and self.fold_tex is not None
        if self._fold_live:
            nb, amp = (np.asarray(a) for a in fold)
            if nb.shape != (len(V), 3) or amp.shape != (len(V),):
                raise ValueError(f"update: fold must be ({len(V)}, 3) normals and ({len(V)},) "
                                 f"amplitudes, got {nb.shape} and {amp.shape}")
            if self._vmap is not None:
                nb, amp = nb[self._vmap], amp[self._vmap]
            # the shader then reads the undisplaced normals from the vertex buffer (draw
            # swaps them in) and only the amplitude from here
            self._normals = (d[:, 3:6].copy(), np.asarray(nb, dtype=np.float32))
            self._foldbo.write(np.ascontiguousarray(amp, dtype=np.float32))
        self._bounds = None   # computed on demand (shadows, backdrop)
        self._src = (V, N)    # the skin model's occlusion is computed on demand
        self._frame += 1

    def _occlusion(self, radius: float) -> np.ndarray | None:
        """The displaced mesh's concavity per source vertex (skin model), once per frame."""
        key = (self._frame, float(radius))
        if self._src is None:
            return None
        if self._ao_key != key:
            V, N = self._src
            if self._adj is None:
                self._adj = mean_adjacency(self._F, self._n_src)
                self._edge2 = mean_edge2(V, self._adj)    # skin stretches little: kept
            self._ao = concavity(V, N=N, radius=radius, adjacency=self._adj, edge2=self._edge2)
            self._ao_key = key
        return self._ao

    def _write_occlusion(self, params: RenderParams) -> None:
        """Write the occlusion per vertex (skin model) when the frame or its radius changed."""
        key = (self._frame, float(params.occlusion_radius), params.occlusion > 0)
        if self._src is None or self._amb_key == key:
            return
        if params.occlusion > 0:
            ao = self._occlusion(params.occlusion_radius)
            if self._vmap is not None:
                ao = ao[self._vmap]
        else:
            ao = np.zeros(self._data.shape[0], dtype=np.float32)
        self._aobo.write(np.ascontiguousarray(ao, dtype=np.float32))
        self._amb_key = key

    def bounds(self) -> tuple[np.ndarray, float]:
        """Centre (3,) and radius of a sphere holding the last vertices (the box's
        half diagonal), for the shadow map and the backdrop.

        Returns
        -------
        centre : (3,) float64 ndarray
            mm.
        radius : float
            mm.
        """
        if self._bounds is None:
            if self._data is None or not len(self._data):
                self._bounds = (np.zeros(3), 1.0)
            else:
                P = self._data[:, 0:3]
                # per column: numpy's axis-0 reductions over 3 columns are much slower
                lo = np.array([P[:, k].min() for k in range(3)], dtype=np.float64)
                hi = np.array([P[:, k].max() for k in range(3)], dtype=np.float64)
                self._bounds = (0.5 * (lo + hi), max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6))
        return self._bounds

    # ---------------------------------------------------------------- drawing
    def _set(self, prog, name: str, value) -> None:
        if name in prog:  # unused uniforms are optimised away
            u = prog[name]
            if isinstance(value, (bytes, bytearray)):
                u.write(value)
            else:
                u.value = value

    def draw(self, params: RenderParams, camera: OrbitCamera, skin: SkinColor | Any,
             framebuffer: Any = None) -> None:
        """Draw one frame.

        Parameters
        ----------
        params : RenderParams
        camera : OrbitCamera
        skin : SkinColor or (3,) RGB or None
            The diffuse and ambient reflectance (Equation 6); None: ``SkinColor()``.
        framebuffer : moderngl.Framebuffer, optional
            Where to draw (the viewer's window, its own size; ``params.size``
            and ``params.samples`` are then not used); None: the offscreen
            buffer of ``params.size`` pixels, read back with :meth:`read`.
        """
        if self.vao is None:
            raise RuntimeError("call set_mesh and update before draw")
        ctx, mgl = self.ctx, self._mgl
        resolve = False
        if framebuffer is None:
            if params.size != self.size or params.samples != self.samples:
                self._make_fbo(params.size, params.samples)
            framebuffer = self.fbo
            if self._msaa_fbo is not None:
                framebuffer, resolve = self._msaa_fbo, True
        w, h = framebuffer.size
        skin = SkinColor() if skin is None else skin
        rgb = skin.rgb() if hasattr(skin, "rgb") else np.asarray(skin, dtype=np.float64)

        with np.errstate(all="ignore"):
            try:
                view = camera.view_matrix()
                proj = camera.projection_matrix(w / max(h, 1))
            except (ZeroDivisionError, OverflowError, FloatingPointError, ValueError):
                view = proj = np.full((4, 4), np.nan)
        if not (np.isfinite(view).all() and np.isfinite(proj).all()):
            raise SceneError("the camera cannot be computed: its distance or target overflow "
                             f"(distance {getattr(camera, 'distance', 0.0):.3g} mm)", place="[render]",
                             fix="give render.distance and render.target in mm, on the scale "
                                 "of the part (0 and [] fit it automatically)")
        # the light is fixed to the camera (a key light from the upper right)
        L = np.asarray(params.light_dir, dtype=np.float64)
        L = view[:3, :3].T @ (L / np.linalg.norm(L))
        ident = np.eye(4)

        ctx.enable(mgl.DEPTH_TEST)
        ctx.disable(mgl.CULL_FACE)
        light_mat = ident
        if params.shadows:
            self._make_shadow(params.shadow_size)
            c, r = self.bounds()
            if params.backdrop:  # the light's box must hold the wall the shadow falls on
                lv = look_at(c + 4.0 * r * L, c)
                lp = orthographic(3.5 * r, 3.5 * r, 0.5 * r, 9.0 * r)
            else:
                lv = look_at(c + 2.0 * r * L, c)
                lp = orthographic(r, r, 0.5 * r, 3.5 * r)
            light_mat = lp @ lv
            self._shadow_fbo.use()
            self._shadow_fbo.clear(depth=1.0)
            self._set(self.shadow_prog, "m_light", _gl(light_mat))
            self._set(self.shadow_prog, "m_model", _gl(ident))
            # slope-scaled depth offset against shadow acne on surfaces at grazing light
            ctx.polygon_offset = (2.0, 4.0)
            # (the light sees a closed part's front faces first too: culled the same way)
            self._render_culled(self.shadow_vao, params)
            ctx.polygon_offset = (0.0, 0.0)

        framebuffer.use()
        ctx.viewport = (0, 0, w, h)
        bg = tuple(float(x) for x in params.background)
        framebuffer.clear(bg[0], bg[1], bg[2], 1.0, depth=1.0)
        nl = max(1, len(params.lafortune_lobes))
        lafortune = params.brdf == "lafortune"
        skin_model = params.brdf == "skin"
        quality = QUALITIES.index(params.quality) if params.quality in QUALITIES else 1
        folds = (self.fold_tex is not None and self._fold_live
                 and bool(getattr(params, "fold_shading", True))
                 and not (skin_model and quality == 0))
        if self._normals is not None and folds != self._vbo_base:
            # per-pixel folds tilt the undisplaced normals; otherwise the frame's
            self._data[:, 3:6] = self._normals[1 if folds else 0]
            self._vbo.write(self._data)
            self._vbo_base = folds
        p = self._program(bool(params.bump_enabled and params.bump > 0), self.combine == "min",
                          params.brdf, bool(params.shadows), nl if lafortune else 1, quality,
                          folds=folds)
        common = {"m_proj": _gl(proj), "m_view": _gl(view), "m_model": _gl(ident),
                  "m_light": _gl(light_mat), "eye": tuple(camera.eye()), "light_dir": tuple(L),
                  "light_intensity": float(params.light_intensity),
                  "ambient": float(params.ambient), "shininess": float(params.shininess),
                  "shadow_bias": 2.0 / max(params.shadow_size, 1) + 1e-3,
                  "shadow_texel": 1.0 / self._shadow_tex.size[0], "shadow_map": 1}
        for name, value in common.items():
            self._set(p, name, value)
        self._set(p, "skin_rgb", tuple(float(x) for x in rgb))
        self._set(p, "bump", float(params.bump))
        self._set(p, "fine_r", self.fine_r)
        # M of s / s_full: the shrinkage is divided per vertex (linear: the same per fragment)
        self._set(p, "inv_s_full", (1.0 / self.fine_s_full[0], 1.0 / self.fine_s_full[1]))
        self._set(p, "specular", float(params.specular))
        self._set(p, "shininess", float(params.shininess))
        if lafortune:
            lobes = np.zeros((nl, 9), dtype=np.float32)
            lobes[:, 6:9] = 1.0   # an all-zero lobe adds 0^1 = 0 (no lobes given)
            if params.lafortune_lobes:
                lobes[:] = np.asarray(params.lafortune_lobes, dtype=np.float32)
            # scale a lobe by k: k (C u.v)^n = (k^(1/n) C u.v)^n
            k = float(params.lafortune_scale)
            if k != 1.0:
                f = k ** (1.0 / lobes[:, 6:9]) if k > 0 else 0.0
                lobes[:, 0:3] *= f
                lobes[:, 3:6] *= f
            self._set(p, "lobe_cxy", np.ascontiguousarray(lobes[:, 0:3]).tobytes())
            self._set(p, "lobe_cz", np.ascontiguousarray(lobes[:, 3:6]).tobytes())
            self._set(p, "lobe_n", np.ascontiguousarray(lobes[:, 6:9]).tobytes())
        if skin_model:
            if "in_ao" in p:
                self._write_occlusion(params)
            # the sky's bands 0 and 1 (linear in the normal; camera-space x, y, z
            # coefficients c3, c1, c2) turned to world space: G_world = G_cam R_view
            G = self._sky[[3, 1, 2]].T.astype(np.float64) @ view[:3, :3]
            self._set(p, "sky0", tuple(float(x) for x in self._sky[0]))
            self._set(p, "sky_grad", np.ascontiguousarray(G.T, dtype=np.float32).tobytes())
            self._set(p, "sh_band2", np.ascontiguousarray(self._sky[4:9]).tobytes())
            self._set(p, "occlusion_strength", float(params.occlusion))
            self._set(p, "scatter", tuple(float(x) for x in params.scatter))
            self._set(p, "spec_alpha", tuple(float(x) for x in params.skin_roughness))
            k = float(params.skin_specular)
            self._set(p, "spec_weight", (0.85 * k, 0.15 * k))
            self._set(p, "cavity_gain", float(params.bump) / float(params.cavity_depth))
            self._set(p, "cavity_strength", float(params.cavity))
        self._set(p, "heights", 0)
        self._set(p, "height_grad", 2)
        # the skin model reads its 8-bit heights and cavities from one mipmap level (the
        # clip and the darkening hardly show it); quality fast also its gradients
        lmn, lml = (mgl.LINEAR_MIPMAP_NEAREST, mgl.LINEAR), (mgl.LINEAR_MIPMAP_LINEAR, mgl.LINEAR)
        grad_filter = lmn if skin_model and quality == 0 else lml
        if self.height_grad.filter != grad_filter:
            self.height_grad.filter = grad_filter
        if skin_model and self.heights8.filter != lmn:
            self.heights8.filter = lmn
        (self.heights8 if skin_model else self.heights).use(location=0)
        self._shadow_tex.use(location=1)
        self.height_grad.use(location=2)
        if "fold_grad" in p:
            self._set(p, "fold_grad", 3)
            self._set(p, "fold_scale", self.fold_scale)
            self.fold_tex.use(location=3)
        self._render_culled(self._vao(p), params)
        if params.backdrop:
            self._draw_backdrop(params, camera, common)
        if resolve:
            ctx.copy_framebuffer(self.fbo, self._msaa_fbo)

    def _render_culled(self, vao, params: RenderParams) -> None:
        """Draw the mesh's triangles, those ``render.cull`` culls with back-face culling."""
        ctx, mgl = self.ctx, self._mgl
        cull = getattr(params, "cull", "auto")
        n_cull = (self.n_triangles if cull == "on" else
                  0 if cull == "off" else int(self._n_hidden or 0))
        if n_cull:
            # the back faces of a closed surface are behind its front faces: not
            # rasterised at all, about a third of a frame on llvmpipe for the hand
            ctx.enable(mgl.CULL_FACE)
            ctx.front_face = "ccw"
            ctx.cull_face = "back"
            vao.render(mgl.TRIANGLES, vertices=3 * n_cull)
            ctx.disable(mgl.CULL_FACE)
        if n_cull < self.n_triangles:
            vao.render(mgl.TRIANGLES, vertices=3 * (self.n_triangles - n_cull),
                       first=3 * n_cull)

    def _draw_backdrop(self, params: RenderParams, camera: OrbitCamera, common: dict) -> None:
        """A square wall behind the part, facing the camera (no bumps, Phong)."""
        c, r = self.bounds()
        view = camera.view_matrix()
        right, up, back = view[0, :3], view[1, :3], view[2, :3]  # back points to the eye
        # just behind the part's farthest point from the camera
        depth = float(np.max((c - self._data[:, 0:3]) @ back)) if len(self._data) else r
        o = c - (max(depth, 0.0) + 0.05 * r) * back
        half = 4.0 * r
        P = np.array([o - half * right - half * up, o + half * right - half * up,
                      o + half * right + half * up, o - half * right + half * up])
        data = np.zeros((4, 8), dtype=np.float32)
        data[:, 0:3] = P
        data[:, 3:6] = back
        if self._bd_vbo is None:
            self._bd_vbo = self.ctx.buffer(reserve=data.nbytes, dynamic=True)
            self._bd_ibo = self.ctx.buffer(np.array([0, 1, 2, 0, 2, 3], np.int32).tobytes())
            self._bd_vaos = {}
        self._bd_vbo.write(data.tobytes())
        p = self._program(False, False, "phong", bool(params.shadows), 1)
        if id(p) not in self._bd_vaos:
            fmt = " ".join(f"{n}f" if name in p else f"{4 * n}x" for name, n in
                           (("in_position", 3), ("in_normal", 3), ("in_shrink", 2)))
            names = [nm for nm in ("in_position", "in_normal", "in_shrink") if nm in p]
            self._bd_vaos[id(p)] = self.ctx.vertex_array(
                p, [(self._bd_vbo, fmt, *names)], index_buffer=self._bd_ibo,
                index_element_size=4)
        self._set(p, "skin_rgb", tuple(float(x) for x in params.backdrop_color))
        for name, value in common.items():   # matrices, light, eye, shadow map
            self._set(p, name, value)
        self._set(p, "specular", 0.0)
        self._shadow_tex.use(location=1)
        self._bd_vaos[id(p)].render(self._mgl.TRIANGLES)

    def read(self) -> np.ndarray:
        """The offscreen image, (size, size, 3) uint8, row 0 at the top.

        Returns
        -------
        (size, size, 3) uint8 ndarray
            The image, pixels, row 0 at the top.
        """
        raw = self.fbo.read(components=3, alignment=1)
        img = np.frombuffer(raw, dtype=np.uint8).reshape(self.size, self.size, 3)
        return np.ascontiguousarray(img[::-1])

    def gl_renderer(self) -> str:
        """The GL_RENDERER string (e.g. ``llvmpipe (LLVM 15.0.7, 256 bits)``).

        Returns
        -------
        str
        """
        return str(self.ctx.info.get("GL_RENDERER", "unknown"))

    def release(self) -> None:
        """Free the GL objects (not the shared context)."""
        for b in (self._bd_vbo, self._bd_ibo, *self._bd_vaos.values()):
            if b is not None:
                b.release()
        self._bd_vbo, self._bd_vaos = None, {}
        for b in (self._vbo, self._uvbo, self._ibo, self._aobo, self._foldbo, self.fold_tex, self.shadow_vao,
                  *self._vaos.values(), self.heights, self.height_grad, self.heights8,
                  self.fbo, self._msaa_fbo, self._shadow_fbo, self._shadow_tex,
                  *self._programs.values(), self.shadow_prog):
            if b is not None:
                b.release()
        self._vaos, self._programs = {}, {}
        self.vao = self.shadow_vao = None


def render_offscreen(V: np.ndarray, F: np.ndarray, UV: np.ndarray | None = None,
                     h1: np.ndarray | None = None, h2: np.ndarray | None = None,
                     s_fine: np.ndarray | None = None, N: np.ndarray | None = None,
                     params: RenderParams | None = None, skin: SkinColor | Any = None,
                     camera: OrbitCamera | None = None, wrap_u: bool | None = None,
                     r: float = 0.5, renderer: Renderer | None = None,
                     s_full=1.0) -> np.ndarray:
    """Render one image offscreen.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray, TextureSpace or None
        Texture coordinates, texture space [0, 1]^2 (None: no fine wrinkles drawn).
    h1, h2 : (S, S) float or None
        Fine-scale height fields (None: no fine wrinkles).
    s_fine : (n, 2) float or None
        Per-vertex shrinkage of the two fine fields.
    N : (n, 3) float or None
        Unit vertex normals (None: computed from V).
    params : RenderParams, optional
        The ``[render]`` table (image size in pixels, light, camera).
    skin : SkinColor or (3,) RGB, optional
        Skin colour (default SkinColor()); RGB in [0, 1].
    camera : OrbitCamera, optional
        Default: from ``params`` (auto-fit to ``V``).
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    r : float
        Fine-scale r of M(s).
    renderer : Renderer, optional
        Reuse one (faster for many images); otherwise one is made and released.
    s_full : float or sequence of 2 floats in (0, 1]
        Each fine field's s_full (see :meth:`Renderer.set_heights`; default 1).

    Returns
    -------
    (size, size, 3) uint8 ndarray
        The image, pixels, row 0 at the top.
    """
    ts = as_texture_space(UV, wrap_u)
    params = RenderParams() if params is None else params
    skin = SkinColor() if skin is None else skin
    own = renderer is None
    rend = Renderer(size=params.size) if own else renderer
    try:
        rend.set_mesh(F, ts)
        if h1 is not None:
            rend.set_heights(h1, h2, r=r, s_full=s_full)
        else:
            rend.set_heights(np.ones((1, 1)), r=r, s_full=s_full)
        rend.update(V, N, s_fine)
        cam = OrbitCamera.from_params(params, V) if camera is None else camera
        rend.draw(params, cam, skin)
        return rend.read()
    finally:
        if own:
            rend.release()
