"""An atlas for a mesh without texture coordinates (a closed scan): charts made by xatlas.

A closed surface (a scanned hand and forearm) has no one-to-one planar or
cylindrical map: every projection folds. :func:`atlas_map` cuts it into charts
and flattens and packs them with `xatlas <https://github.com/jpcy/xatlas>`_
(its Python binding, PyPI ``xatlas``). The result is in libigl's TC/FTC
convention, as :class:`skinwrinkles.mesh.mesh.Mesh` keeps a file's UVs: UV
(k, 2), one row per atlas vertex, and FUV (m, 3), the corners' rows, so that
``V, F`` stay the welded surface and the render mesh split at the chart seams
is :func:`skinwrinkles.mesh.geometry.split_at_seams` ``(F, FUV)``.

How it is made, so that it is deterministic and unit-free:

1. the mesh is centred and scaled to unit area (metres or millimetres give the
   same charts);
2. xatlas grows the charts (``fix_winding`` on, so no chart comes out
   mirrored) and packs them without ``rotate_charts`` (xatlas rotates a chart
   by 90 degrees by transposing it, which mirrors it);
3. the charts are packed again (xatlas' packer alone, ``add_uv_mesh``) into one
   ``size`` x ``size`` image, ``padding`` texels apart, shrinking the texel
   density until they fit in one image; the charts keep their shape and
   orientation, the scale is the same in u and v and the same on every chart.

v is up, as everywhere in this project (texel centre (i, j) of an N x N map
is UV ((i + 0.5) / N, 1 - (j + 0.5) / N)); a triangle counter-clockwise seen
from outside is counter-clockwise in the atlas.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skinwrinkles.core.checks import check_F, check_number, check_V
from skinwrinkles.core.errors import MappingError
from skinwrinkles.mesh.geometry import split_at_seams
from skinwrinkles.texture.quality import jacobian_scale, mapping_report, signed_areas

__all__ = ["AtlasReport", "atlas_map"]


@dataclass
class AtlasReport:
    """What :func:`atlas_map` made.

    Attributes
    ----------
    charts : int
        The number of charts (UV islands).
    chart_of_face : (m,) int64 ndarray
        The chart of each triangle.
    size : int
        Side of the square image the atlas is packed for, texels.
    padding : int
        Texels between charts asked for.
    utilization : float
        Share of the image the charts cover.
    texel_mm : float
        Median millimetres per texel (the same scale on every chart, up to the
        flattening's distortion).
    scale_spread : float
        90th / 10th percentile of the triangles' mm per texture unit
        (:func:`skinwrinkles.texture.quality.jacobian_scale`; 1 = no area distortion).
    flipped : int
        Triangles whose texture-space orientation is clockwise (0 expected).
    unmapped : int
        Triangles of zero texture area (0 expected).
    quality : dict
        :func:`skinwrinkles.texture.quality.mapping_report` of the split mesh
        (overlaps, area and angle distortion).
    seconds : float
        Time taken.
    """

    charts: int
    chart_of_face: np.ndarray
    size: int
    padding: int
    utilization: float
    texel_mm: float
    scale_spread: float
    flipped: int
    unmapped: int
    quality: dict = field(default_factory=dict)
    seconds: float = 0.0

    def summary(self) -> dict:
        """The report as plain numbers (for JSON): everything but ``chart_of_face``.

        Returns
        -------
        dict
            The counts, sizes and scales, and the numbers of ``quality``.
        """
        out = {k: getattr(self, k) for k in ("charts", "size", "padding", "utilization",
                                              "texel_mm", "scale_spread", "flipped",
                                              "unmapped", "seconds")}
        out["quality"] = {k: v for k, v in self.quality.items()
                          if isinstance(v, (int, float, bool))}
        return out


def _pack(uv_texels: np.ndarray, idx: np.ndarray, size: int, padding: int):
    """Pack charts given in texels into one size x size image: (vmapping, indices, uv)."""
    import xatlas
    span = float(np.ptp(uv_texels, axis=0).max()) if len(uv_texels) else 1.0
    scale = 1.0
    for _ in range(40):
        atlas = xatlas.Atlas()
        atlas.add_uv_mesh(np.ascontiguousarray(uv_texels, np.float32),
                          np.ascontiguousarray(idx, np.uint32))
        po = xatlas.PackOptions()
        po.resolution = int(size)
        po.padding = int(padding)
        po.texels_per_unit = float(scale)
        po.rotate_charts = False
        po.bilinear = True
        atlas.generate(pack_options=po)
        if atlas.atlas_count == 1:
            vm, ind, uv = atlas[0]
            return (np.asarray(vm, np.int64), np.asarray(ind, np.int64).reshape(-1, 3),
                    np.asarray(uv, np.float64), float(atlas.utilization), scale)
        scale *= 0.93
    raise MappingError(f"the {len(idx)} triangles' charts do not fit one {size} x {size} "
                       f"image with {padding} texels of padding (extent {span:.0f})",
                       place="atlas", fix="give a larger size or a smaller padding")


def atlas_map(V: np.ndarray, F: np.ndarray, size: int = 1024, padding: int = 2,
              max_chart_area: float = 0.0, max_cost: float = 2.0
              ) -> tuple[np.ndarray, np.ndarray, AtlasReport]:
    """Charts and texture coordinates for a mesh without them (xatlas), packed in [0, 1]^2.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertices (mm, or any unit: the mesh is scaled to unit area first).
    F : (m, 3) int ndarray
        Triangles, counter-clockwise seen from outside.
    size : int
        Side of the square texture the atlas is packed for, texels (16..16384).
    padding : int
        Texels kept free between charts (>= 0), so that a texel filter or a
        carved furrow does not bleed from one chart into the next.
    max_chart_area : float
        Largest chart as a share of the surface's area (0 = no limit).
    max_cost : float
        xatlas' chart-growing cost limit (lower: more, flatter charts).

    Returns
    -------
    UV : (k, 2) float64 ndarray
        One texture coordinate per atlas vertex, v up, in the unit square.
    FUV : (m, 3) int64 ndarray
        Each corner's row of UV (corner j of triangle i is ``UV[FUV[i, j]]``).
    report : AtlasReport
        Charts, packing, scale and distortion.

    Raises
    ------
    ValueError
        For bad arrays or options.
    MappingError
        When the charts do not fit one image.

    Examples
    --------
    >>> import trimesh
    >>> s = trimesh.creation.icosphere(subdivisions=2, radius=10.0)
    >>> UV, FUV, rep = atlas_map(s.vertices, s.faces, size=256)
    >>> FUV.shape == s.faces.shape, rep.flipped, bool((UV >= 0).all() and (UV <= 1).all())
    (True, 0, True)
    """
    import time

    import xatlas
    t0 = time.perf_counter()
    V = check_V(V)
    F = check_F(F, len(V))
    check_number(size, "size", 16, 16384, integer=True)
    check_number(padding, "padding", 0, 256, integer=True)
    check_number(max_chart_area, "max_chart_area", 0.0, 1.0)
    check_number(max_cost, "max_cost", 0.0)
    a3 = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    area = float(a3.sum())
    if not area > 0:
        raise ValueError("the mesh has no area")
    Vn = (V - V.mean(axis=0)) / np.sqrt(area)
    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(Vn, np.float32), np.ascontiguousarray(F, np.uint32))
    co = xatlas.ChartOptions()
    co.fix_winding = True
    co.max_cost = float(max_cost)
    co.max_chart_area = float(max_chart_area)
    po = xatlas.PackOptions()
    po.resolution = int(size)
    po.padding = int(padding)
    po.rotate_charts = False
    po.bilinear = True
    atlas.generate(co, po)
    vm1, idx1, uv1 = atlas[0]
    vm1 = np.asarray(vm1, np.int64)
    idx1 = np.asarray(idx1, np.int64).reshape(-1, 3)
    n_charts = int(atlas.chart_count)
    chart = np.full(len(F), -1, np.int64)
    for c in range(n_charts):
        chart[np.asarray(atlas.get_mesh_chart(0, c).faces, np.int64)] = c
    # the charts in texels of the first packing (xatlas divides u by its width, v by its height)
    uvt = np.asarray(uv1, np.float64) * [atlas.width, atlas.height]
    vm2, idx, uv, util, _ = _pack(uvt, idx1, size, padding)
    vertex_of = vm1[vm2]
    if not np.array_equal(vertex_of[idx], F):
        raise MappingError("xatlas changed the triangles' order or corners", place="atlas",
                           fix="report this (xatlas version) as a bug")
    UV = np.ascontiguousarray(uv)
    FUV = np.ascontiguousarray(idx)
    # report: orientation, area, scale, overlaps on the split mesh
    sa = signed_areas(UV[FUV])
    tiny = 1e-14
    Vs = V[vertex_of]
    js = jacobian_scale(Vs, FUV, UV)
    fin = js[np.isfinite(js)]
    quality = mapping_report(Vs, FUV, UV)
    rep = AtlasReport(
        charts=n_charts, chart_of_face=chart, size=int(size), padding=int(padding),
        utilization=util,
        texel_mm=float(np.median(fin) / size) if fin.size else float("inf"),
        scale_spread=float(np.percentile(fin, 90) / np.percentile(fin, 10)) if fin.size
        else float("inf"),
        flipped=int((sa < -tiny).sum()), unmapped=int((np.abs(sa) <= tiny).sum()),
        quality=quality, seconds=time.perf_counter() - t0)
    return UV, FUV, rep
