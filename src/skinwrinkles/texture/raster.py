"""Rasterising the mapped mesh into texture-space images.

The furrow carving of Section 5.2 works in images of the texture space: it
needs, for every texel, the triangle the texel's centre falls in (to
interpolate the direction field from "the three vertices of the triangle to
which P belongs") and a mask of where the mesh maps (the initial occupancy
image). The shrinkage maps of Section 7 need per-vertex values interpolated
over the texture. This module does both, with a compiled scan-line-free
rasteriser (bounding box + barycentric test per texel centre).

Conventions: an image is (size, size); row 0 is v = 1 and column 0 is u = 0;
texel (i, j) has its centre at u = (j + 0.5) / size, v = 1 - (i + 0.5) / size.
With ``wrap_u`` the u axis is periodic (cylindrical mapping): a triangle that
straddles the seam u = 0/1 is unwrapped (its corners' u made contiguous) and
drawn with its columns taken modulo ``size``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from skinwrinkles.mesh.geometry import corner_uv
from skinwrinkles.texture.uv import uv_and_wrap

__all__ = ["corner_uv", "rasterize", "triangle_index_image", "rasterize_attribute",
           "sample_image", "uv_to_pixel", "pixel_to_uv"]


def uv_to_pixel(uv: np.ndarray, size: int) -> np.ndarray:
    """Texture coordinates to continuous pixel coordinates (x = column, y = row).

    Texel (i, j) covers x in [j, j+1), y in [i, i+1); y grows downwards (v = 1 is y = 0).

    Parameters
    ----------
    uv : (..., 2) float array_like
        Points in texture space [0, 1]^2, v up.
    size : int
        Image side, pixels.

    Returns
    -------
    (..., 2) float64 ndarray
        Pixel coordinates (x = column, y = row), continuous.
    """
    uv = np.asarray(uv, dtype=np.float64)
    return np.stack([uv[..., 0] * size, (1.0 - uv[..., 1]) * size], axis=-1)


def pixel_to_uv(xy: np.ndarray, size: int) -> np.ndarray:
    """The inverse of :func:`uv_to_pixel`.

    Parameters
    ----------
    xy : (..., 2) float array_like
        Pixel coordinates (x = column, y = row).
    size : int
        Image side, pixels.

    Returns
    -------
    (..., 2) float64 ndarray
        Points in texture space, v up.
    """
    xy = np.asarray(xy, dtype=np.float64)
    return np.stack([xy[..., 0] / size, 1.0 - xy[..., 1] / size], axis=-1)


@njit(cache=True)
def _rasterize_kernel(cxy, size, wrap, want_bary):
    tri = np.full((size, size), -1, np.int32)
    bary = np.zeros((size, size, 3) if want_bary else (1, 1, 3), np.float64)
    eps = 1e-9
    for t in range(cxy.shape[0]):
        x0, y0 = cxy[t, 0, 0], cxy[t, 0, 1]
        x1, y1 = cxy[t, 1, 0], cxy[t, 1, 1]
        x2, y2 = cxy[t, 2, 0], cxy[t, 2, 1]
        det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if abs(det) < 1e-14:
            continue  # degenerate in texture space: covers no texel centre
        inv = 1.0 / det
        jmin = int(np.floor(min(x0, min(x1, x2)) - 0.5))
        jmax = int(np.ceil(max(x0, max(x1, x2)) - 0.5))
        imin = int(np.floor(min(y0, min(y1, y2)) - 0.5))
        imax = int(np.ceil(max(y0, max(y1, y2)) - 0.5))
        if imin < 0:
            imin = 0
        if imax > size - 1:
            imax = size - 1
        if not wrap:
            if jmin < 0:
                jmin = 0
            if jmax > size - 1:
                jmax = size - 1
        for i in range(imin, imax + 1):
            py = i + 0.5
            for j in range(jmin, jmax + 1):
                px = j + 0.5
                b1 = ((px - x0) * (y2 - y0) - (x2 - x0) * (py - y0)) * inv
                b2 = ((x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)) * inv
                b0 = 1.0 - b1 - b2
                if b0 >= -eps and b1 >= -eps and b2 >= -eps:
                    jj = j % size if wrap else j
                    tri[i, jj] = t
                    if want_bary:
                        bary[i, jj, 0] = b0
                        bary[i, jj, 1] = b1
                        bary[i, jj, 2] = b2
    return tri, bary


def rasterize(uv: np.ndarray, F: np.ndarray, size: int,
              wrap_u: bool | None = None, FUV: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """The triangle under each texel centre and the centre's barycentric coordinates.

    Parameters
    ----------
    uv : (n, 2) float
        Texture coordinates in [0, 1]^2, v up.
    F : (m, 3) int
        Triangles.
    size : int
        Image side in texels.
    wrap_u : bool
        u is periodic (cylindrical mapping).
    FUV : (m, 3) int, optional
        Per-corner rows of ``uv`` (libigl's FTC; a mesh with UV seams): corner j of
        triangle i is at ``uv[FUV[i, j]]``. Default: ``F`` (one UV per vertex).

    Returns
    -------
    tri : (size, size) int32
        Triangle index, -1 where no triangle maps.
    bary : (size, size, 3) float64
        Barycentric coordinates of the texel centre in ``tri`` (0 outside).
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    size = int(size)
    cxy = uv_to_pixel(corner_uv(uv, F if FUV is None else np.asarray(FUV, dtype=np.int64),
                                wrap_u), size)
    return _rasterize_kernel(np.ascontiguousarray(cxy), size, bool(wrap_u), True)


def triangle_index_image(uv: np.ndarray, F: np.ndarray, size: int,
                         wrap_u: bool | None = None, FUV: np.ndarray | None = None) -> np.ndarray:
    """(size, size) int32 image of the triangle under each texel centre (-1 outside).

    See :func:`rasterize` for the parameters (this one allocates no barycentric image).

    Parameters
    ----------
    uv : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2, v up (a TextureSpace brings its ``wrap_u``).
    F : (m, 3) int ndarray
        Triangles.
    size : int
        Image side, pixels.
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.
    FUV : (m, 3) int ndarray, optional
        Per-corner rows of ``uv`` (see :func:`rasterize`).

    Returns
    -------
    (size, size) int32 ndarray
        Triangle index under each texel centre, -1 where no triangle maps.
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    size = int(size)
    cxy = uv_to_pixel(corner_uv(uv, F if FUV is None else np.asarray(FUV, dtype=np.int64),
                                wrap_u), size)
    return _rasterize_kernel(np.ascontiguousarray(cxy), size, bool(wrap_u), False)[0]


def rasterize_attribute(uv: np.ndarray, F: np.ndarray, values: np.ndarray, size: int,
                        wrap_u: bool | None = None, FUV: np.ndarray | None = None) -> np.ndarray:
    """Per-vertex values interpolated over the texture (barycentric; NaN outside the mesh).

    Parameters
    ----------
    uv : (n, 2) float, or (k, 2) with ``FUV``
    F : (m, 3) int
    values : (n,) or (n, c) float, per vertex of ``F``
    size : int
    wrap_u : bool
    FUV : (m, 3) int, optional
        Per-corner rows of ``uv`` (a mesh with UV seams; see :func:`rasterize`).

    Returns
    -------
    (size, size) or (size, size, c) float64
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    values = np.asarray(values, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    tri, bary = rasterize(uv, F, size, wrap_u, FUV)   # (uv, wrap_u) unpacked above
    inside = tri >= 0
    vals = values.reshape(len(values), -1)
    out = np.full((size, size, vals.shape[1]), np.nan)
    corners = F[tri[inside]]                                   # (k, 3)
    b = bary[inside]                                            # (k, 3)
    out[inside] = np.einsum("kc,kcd->kd", b, vals[corners])
    return out[:, :, 0] if values.ndim == 1 else out


def sample_image(img: np.ndarray, uv_points: np.ndarray, wrap_u: bool = False) -> np.ndarray:
    """Bilinear samples of an image at texture-space points.

    Parameters
    ----------
    img : (size, size) or (size, size, c) array
        Row 0 is v = 1. NaN texels propagate to the samples that touch them.
    uv_points : (k, 2) float
    wrap_u : bool
        Columns wrap around (u periodic); otherwise they are clamped to the edge.

    Returns
    -------
    (k,) or (k, c) float64
    """
    img = np.asarray(img)      # (the texels read are converted, not a whole 8K map)
    h, w = img.shape[:2]
    p = np.asarray(uv_points, dtype=np.float64).reshape(-1, 2)
    x = p[:, 0] * w - 0.5
    y = (1.0 - p[:, 1]) * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = x - x0
    fy = y - y0
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    x1 = x0 + 1
    y1 = y0 + 1
    if wrap_u:
        x0 %= w
        x1 %= w
    else:
        x0 = np.clip(x0, 0, w - 1)
        x1 = np.clip(x1, 0, w - 1)
    y0 = np.clip(y0, 0, h - 1)
    y1 = np.clip(y1, 0, h - 1)
    if img.ndim == 3:
        fx = fx[:, None]
        fy = fy[:, None]
    def at(yy, xx):
        return img[yy, xx].astype(np.float64)

    top = at(y0, x0) * (1 - fx) + at(y0, x1) * fx
    bot = at(y1, x0) * (1 - fx) + at(y1, x1) * fx
    return top * (1 - fy) + bot * fy
