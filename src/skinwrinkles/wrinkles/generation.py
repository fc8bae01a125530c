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
from skinwrinkles.wrinkles.refinement import RefineReport, refine_mesh

__all__ = ["LargeResult", "apply_large_wrinkles"]


@dataclass
class LargeResult:
    """The large-scale wrinkles applied to a body part (:func:`apply_large_wrinkles`).

    V, F, UV : the refined mesh before displacement (the first rows are the
        input's vertices). attributes : the carried per-vertex data, refined.
    normals : (n, 3) unit normals the wrinkles displace along (the input mesh's
        vertex normals interpolated over the refinement, so the displacement
        follows the smooth surface, not the facets of the coarse triangles).
    wrinkles : the WrinkleSet over the refined mesh. wrinkled : (n, 3) the
        displaced vertices. refine : the refinement's RefineReport.
    timings : seconds of "refinement" and "generation" (a full regeneration).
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
                         wrap_u: bool = False, attributes: dict | None = None) -> LargeResult:
    """Refine a body part around its wrinkles and displace it (Section 6, whole).

    Parameters
    ----------
    V : (n, 3) mm. F : (m, 3). UV : (n, 2) texture space. options : LargeOptions.
    wrap_u : bool, u periodic. attributes : per-vertex arrays to carry through the
        refinement (skin weights, blend-shape deltas, ...).

    Raises
    ------
    ResourceError
        The refinement would exceed ``options.max_triangles``.
    """
    import time

    attrs = dict(attributes or {})
    if "_normal" in attrs:
        raise ValueError("the attribute name '_normal' is reserved")
    attrs["_normal"] = vertex_normals(V, F)
    rep = RefineReport()
    t0 = time.perf_counter()
    V2, F2, UV2, at2 = refine_mesh(V, F, UV, options.wrinkles, options, attributes=attrs,
                                   wrap_u=wrap_u, report=rep)
    t_ref = time.perf_counter() - t0
    N = at2.pop("_normal")
    ln = np.linalg.norm(N, axis=1)
    N = np.where(ln[:, None] > 0, N / np.where(ln > 0, ln, 1.0)[:, None], 0.0)
    t0 = time.perf_counter()
    ws = WrinkleSet(V2, F2, UV2, options.wrinkles, options, wrap_u=wrap_u)
    Vw = ws.displace(V2, N)
    t_gen = time.perf_counter() - t0
    return LargeResult(V=V2, F=F2, UV=UV2, attributes=at2, normals=N, wrinkles=ws,
                       wrinkled=Vw, refine=rep,
                       timings={"refinement": t_ref, "generation": t_gen})
