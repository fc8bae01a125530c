"""A body part with its large-scale wrinkles generated: refined, then displaced (Section 6).

:func:`apply_large_wrinkles` is the whole of Section 6 in one call: adaptive
refinement around the Bezier furrows (:mod:`skinwrinkles.wrinkles.refinement`),
then every vertex near a furrow moved along its normal by S(l)
(:mod:`skinwrinkles.wrinkles.large_scale`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skinwrinkles.mesh.geometry import vertex_normals
from skinwrinkles.wrinkles.large_scale import LargeOptions, WrinkleSet
from skinwrinkles.texture.uv import as_texture_space
from skinwrinkles.wrinkles.refinement import RefineReport, refine_mesh

__all__ = ["LargeResult", "apply_large_wrinkles"]


@dataclass
class LargeResult:
    """The large-scale wrinkles applied to a body part (:func:`apply_large_wrinkles`).

    Attributes
    ----------
    V : (n, 3) float64 ndarray
        The refined mesh before displacement, mm (the first rows are the input's vertices).
    F : (m, 3) int64 ndarray
        Its triangles.
    UV : (n, 2) float64 ndarray
        Its texture coordinates, texture space [0, 1]^2.
    attributes : dict of str -> (n, ...) ndarray
        The carried per-vertex data, refined.
    normals : (n, 3) float64 ndarray
        Unit normals the wrinkles displace along (the input mesh's vertex
        normals interpolated over the refinement, so the displacement follows
        the smooth surface, not the facets of the coarse triangles).
    wrinkles : WrinkleSet
        The wrinkles over the refined mesh.
    wrinkled : (n, 3) float64 ndarray
        The displaced vertices, mm.
    refine : RefineReport
        What the refinement did.
    timings : dict of str -> float
        Seconds of "refinement" and "generation" (a full regeneration).
    """

    V: np.ndarray
    F: np.ndarray
    UV: np.ndarray
    attributes: dict
    normals: np.ndarray
    wrinkles: "WrinkleSet"
    wrinkled: np.ndarray
    refine: object
    timings: dict


def apply_large_wrinkles(V: np.ndarray, F: np.ndarray, UV: np.ndarray, options: LargeOptions,
                         wrap_u: bool | None = None, attributes: dict | None = None) -> LargeResult:
    """Refine a body part around its wrinkles and displace it (Section 6, whole).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    options : LargeOptions
        The ``[large]`` table: the wrinkles and how to refine around them.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    attributes : dict of str -> (n, ...) ndarray, optional
        Per-vertex arrays to carry through the refinement (skin weights,
        blend-shape deltas, ...).

    Returns
    -------
    LargeResult
        The refined mesh (V (n2, 3) mm, F, UV (n2, 2)), its carried
        attributes, unit normals (n2, 3), the WrinkleSet, the displaced
        vertices ``wrinkled`` (n2, 3) mm, the refinement report and timings (s).

    Raises
    ------
    ResourceError
        The refinement would exceed ``options.max_triangles``.
    """
    import time

    ts = as_texture_space(UV, wrap_u)
    attrs = dict(attributes or {})
    if "_normal" in attrs:
        raise ValueError("the attribute name '_normal' is reserved")
    attrs["_normal"] = vertex_normals(V, F)
    rep = RefineReport()
    t0 = time.perf_counter()
    V2, F2, UV2, at2 = refine_mesh(V, F, ts, options.wrinkles, options, attributes=attrs,
                                   report=rep)
    t_ref = time.perf_counter() - t0
    N = at2.pop("_normal")
    ln = np.linalg.norm(N, axis=1)
    N = np.where(ln[:, None] > 0, N / np.where(ln > 0, ln, 1.0)[:, None], 0.0)
    t0 = time.perf_counter()
    ws = WrinkleSet(V2, F2, ts.with_UV(UV2), options.wrinkles, options)
    Vw = ws.displace(V2, N)
    t_gen = time.perf_counter() - t0
    return LargeResult(V=V2, F=F2, UV=UV2, attributes=at2, normals=N, wrinkles=ws,
                       wrinkled=Vw, refine=rep,
                       timings={"refinement": t_ref, "generation": t_gen})
