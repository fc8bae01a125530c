"""Wrinkles from motion: direction fields and large wrinkles from how the skin compresses.

:func:`infer` takes a rest surface (V, F, UV) and deformed poses of it and
returns two direction fields and the large-scale wrinkles as ordinary scene
entries (:class:`~skinwrinkles.fields.direction_field.FieldSpec`,
:class:`~skinwrinkles.wrinkles.large_scale.Wrinkle`); :func:`infer_scene` does
the same for a scene's animation (through
:class:`~skinwrinkles.session.runtime.Session`) and gives back the scene with
its fields and wrinkles replaced, which :func:`save_inferred` writes as TOML.

The rules (docs/guide.md, "Wrinkles from motion"):

* **Field 1** runs along the least compressed direction (furrows form across
  the direction in which skin shortens, the paper's Sections 3 and 7), with
  ``m = m_min + (m_max - m_min) min(c / c_full, 1)``; where the compression is
  below ``threshold`` it falls back to the scene's own field (or +u at
  ``m_min``). **Field 2** crosses it at ``cross_angle`` degrees with
  ``cross_ratio`` of its magnitude, as the second family of the paper's
  Figure 4 does.
* **Large wrinkles** run through the ridges of the compression where it
  exceeds ``threshold`` (:func:`~skinwrinkles.inference.tracing.trace_wrinkles`),
  ``wavelength`` mm apart. The traced compression is the metrics averaged to
  the vertices, which on a coarse mesh is lower than the triangles' own at the
  edge of a compressed region and along a narrow band; so a curve, once seeded,
  goes on while it stays above ``threshold`` times that loss as measured on the
  mesh (``hysteresis``, :meth:`~skinwrinkles.inference.tracing.CompressionGrid.continuation`:
  0.74 to 0.89 of the threshold on the bundled hand, of 5 mm edges at the
  knuckles; 0.99 on the ICT face, of 2 mm). Depth follows the buckling of an inextensible layer,
  whose excess length ``c`` folds into a sine of wavelength lambda and amplitude
  ``A = lambda sqrt(c) / pi`` (arc length of a sine: ``(pi A / lambda)^2 = c``
  to first order): ``d = depth_scale * A``, ``depth_scale`` the share of the
  shortening that buckles rather than compresses the dermis in plane. The
  width is ``w = lambda / 4 * (0.5 + 0.5 min(c / c_full, 1))``: at the full
  compression the bulges of Equation 2 (peak at 2 w) meet halfway between
  neighbours. ``r`` is the rest pose's compression over the wrinkle's
  (0 where the wrinkle appears only in motion), ``s_full`` the wrinkle's
  mean compression in its pose (so M reaches 1 there).

The default wavelength, 10 mm, is the spacing of horizontal forehead furrows
(measured here on the ICT-FaceKit brow raise: the ripple troughs above the
brows are 8 to 12 mm apart); by the wrinkling law of a stiff sheet on a soft
foundation (Cerda and Mahadevan 2003, lambda ~ (B / K)^(1/4)) it depends on the
skin's bending stiffness and the foundation, not on how much it compresses,
so one wavelength serves every pose. It does depend on the skin's thickness
(for a stiff layer on a soft foundation lambda grows as the layer's thickness,
2 pi t (E / 3 E_s)^(1/3)), and the skin round the eyes is the thinnest of the
face (about 0.5 mm against 1.5 to 2 mm on the forehead): crow's feet lie 2 to 4
mm apart. So a second pass traces at ``short_wavelength`` where the first left
compressed skin uncovered (seeds and curves at least half a long wavelength
from its curves): compressed patches too small for a 10 mm furrow (the outer
eye corners of a smile, the mouth's corners) get short wrinkles, and the
forehead's gaps between furrows the occasional short one. Its default, 4 mm,
is the long end of the crow's feet's spacing and about the shortest that a
face mesh of 2 mm edges round the eyes carries (the ICT-FaceKit's; of 3 to 6
mm tried there, 4 mm brings the brow raise, the inner and outer raise and both
smiles nearest the scan, the frown unchanged; 5 mm also the frown, but the
mouth's smile then moves away). Give 3 mm on a finer mesh, 0 for one pass.

References
----------
E. Cerda and L. Mahadevan, Geometry and physics of wrinkling, Phys. Rev. Lett.
90, 074302 (2003). B. Jobard and W. Lefer, Creating evenly-spaced streamlines
of arbitrary density, Visualization in Scientific Computing 1997. P. J.
Schneider, An algorithm for automatically fitting digitized curves, Graphics
Gems (1990).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from skinwrinkles.core.checks import check_array, check_F, check_V
from skinwrinkles.core.params import document_fields, param
from skinwrinkles.fields.direction_field import DirectionVector, FieldSpec
from skinwrinkles.inference.compression import (Compression, check_poses, compression_from_metrics,
                                                triangle_metrics, to_vertices)
from skinwrinkles.inference.tracing import (CompressionGrid, Seams, compression_grid,
                                            fit_beziers, surface_points, trace_wrinkles)
from skinwrinkles.wrinkles.large_scale import Wrinkle

__all__ = ["InferOptions", "InferResult", "InferredWrinkle", "infer", "fields_from_compression",
           "wrinkle_supports_s_full", "mean_curvature", "fold_of", "weld_of"]


@document_fields
@dataclass
class InferOptions:
    """Options of :func:`infer` (``skinwrinkles infer --set infer.KEY=VALUE``)."""

    threshold: float = param(0.08, lo=0.0, hi=0.9,
                             doc="least compression (1 - smallest stretch) a large wrinkle "
                                 "runs through, and below which the fields fall back")
    c_full: float = param(0.3, lo=0.01, hi=1.0,
                          doc="compression at which m, the width and the depth stop growing")
    wavelength: float = param(10.0, lo=0.5, hi=200.0,
                              doc="spacing of neighbouring large wrinkles, mm (forehead "
                                  "furrows: about 10 mm)")
    depth_scale: float = param(0.2, lo=0.0, hi=2.0, lo_open=True,
                               doc="share of the shortening that buckles: d = depth_scale "
                                   "* wavelength * sqrt(c) / pi")
    min_length: float = param(2.0, lo=0.0, hi=100.0,
                              doc="shortest large wrinkle, in wavelengths")
    tolerance: float = param(0.2, lo=0.01, hi=10.0,
                             doc="largest distance of the traced curve from its Beziers, mm")
    max_wrinkles: int = param(40, lo=0, hi=1000, doc="most traced curves")
    m_min: float = param(0.2, lo=0.0, hi=1.0, doc="field magnitude where nothing compresses")
    m_max: float = param(0.8, lo=0.0, hi=1.0, doc="field magnitude at c_full")
    cross_angle: float = param(60.0, lo=0.0, hi=90.0,
                               doc="angle of field 2 to field 1, degrees")
    cross_ratio: float = param(0.6, lo=0.0, hi=1.0, doc="field 2's magnitude over field 1's")
    vectors: int = param(8, lo=2, hi=64,
                         doc="direction vectors per side of texture space (a grid of them)")
    grid: int = param(384, lo=32, hi=4096, doc="texels per side of the tracing grid")
    smooth: float = param(1.0, lo=0.0, hi=50.0, doc="smoothing of the compression, mm")
    short_wavelength: float = param(
        4.0, lo=0.0, hi=200.0,
        doc="a second, shorter wavelength, mm (0: none): traced after the first "
            "where its wrinkles left compressed skin uncovered (crow's feet: "
            "3 to 5 mm, the thin skin round the eyes)")
    fold: bool = param(True, doc="seed and steer the wrinkles where the compressed skin also "
                                 "bends inward (the mean curvature drops), not only where it "
                                 "compresses most")
    hysteresis: bool = param(True, doc="a curve goes on while the compression stays above "
                                       "threshold times what averaging it to the vertices "
                                       "loses on this mesh (the median ratio to the "
                                       "triangles' own where they reach threshold; false: "
                                       "it stops at threshold)")
    follow_field: bool = param(False, doc="where no ridge of the priority lies within a "
                                          "quarter wavelength across a curve, it follows "
                                          "the field's streamline (false: it also moves up "
                                          "the slope, by a quarter wavelength in all until a "
                                          "ridge is in reach again)")

    def validate(self) -> None:
        """Check the values together.

        Raises
        ------
        ValueError
            m_min above m_max.
        """
        if self.m_min > self.m_max:
            raise ValueError(f"infer.m_min ({self.m_min}) must not exceed m_max ({self.m_max})")


@dataclass
class InferredWrinkle:
    """One traced wrinkle: its Bezier pieces and the values of the scene entries.

    Attributes
    ----------
    name : str
    control_points_uv : (n, 4, 2) ndarray
        The cubic Bezier pieces, texture space.
    polyline_uv : (k, 2) ndarray
        The traced curve, texture space.
    polyline : (k, 3) ndarray
        The traced curve on the rest surface, mm.
    depth, width : float
        mm.
    r, s_full : float
        Equation 5's r, and the shrinkage at which it reaches full height.
    pose : int
        The pose of the largest compression along it.
    compression : float
        Mean compression along it in that pose.
    """

    name: str
    control_points_uv: np.ndarray
    polyline_uv: np.ndarray
    polyline: np.ndarray
    depth: float
    width: float
    r: float
    s_full: float
    pose: int
    compression: float

    def wrinkles(self) -> list[Wrinkle]:
        """The scene entries, one per Bezier piece.

        Returns
        -------
        list of Wrinkle
            Named ``name-k`` when there are several pieces; the inner ends
            have ``taper = 0`` (the pieces join), the outer ones the default.
        """
        out = []
        n = len(self.control_points_uv)
        for k, C in enumerate(self.control_points_uv):
            C = np.clip(C, 0.0, 1.0)
            out.append(Wrinkle(name=self.name if n == 1 else f"{self.name}-{k}",
                               control=[[round(float(a), 6), round(float(b), 6)] for a, b in C],
                               depth=round(self.depth, 4), width=round(self.width, 4),
                               r=round(self.r, 4), taper=None if k in (0, n - 1) else 0.0))
        return out

    def record(self, poses: list[str] | None = None) -> dict:
        """The JSON record (an entry of ``infer.json``).

        Parameters
        ----------
        poses : list of str, optional
            Names of the poses (the record's ``pose``; default its index).

        Returns
        -------
        dict
            ``control_points_uv``, ``polyline``, ``depth``, ``width``, ``r``,
            ``s_full``, ``pose``, ``pose_index``, ``compression``, ``length_mm``.
        """
        return {"name": self.name,
                "control_points_uv": np.round(self.control_points_uv, 6).tolist(),
                "polyline": np.round(self.polyline, 4).tolist(),
                "depth": self.depth, "width": self.width, "r": self.r, "s_full": self.s_full,
                "pose": poses[self.pose] if poses else self.pose, "pose_index": self.pose,
                "compression": self.compression,
                "length_mm": float(np.linalg.norm(np.diff(self.polyline, axis=0), axis=1).sum())}


@dataclass
class InferResult:
    """What :func:`infer` found.

    Attributes
    ----------
    fields : list of FieldSpec
        The two direction fields (``kind = "line"``).
    wrinkles : list of InferredWrinkle
        The traced large wrinkles.
    compression : Compression
        Per pose and triangle.
    vertex_compression : (p, n) ndarray
        Per pose and vertex, ``1 - lambda_1``.
    vertex_direction : (p, n, 2) ndarray
        Per pose and vertex, the unit UV direction of the shortening.
    grid : CompressionGrid
        The aggregated compression on the tracing grid.
    seconds : dict
        Time per step.
    """

    fields: list
    wrinkles: list
    compression: Compression
    vertex_compression: np.ndarray
    vertex_direction: np.ndarray
    grid: CompressionGrid
    seconds: dict = field(default_factory=dict)

    def scene_wrinkles(self) -> list[Wrinkle]:
        """Every wrinkle's scene entries, in order.

        Returns
        -------
        list of Wrinkle
            The Bezier pieces of all the wrinkles.
        """
        return [w for iw in self.wrinkles for w in iw.wrinkles()]


def wrinkle_supports_s_full() -> bool:
    """Whether this build's ``[[large.wrinkles]]`` entries take an ``s_full`` key.

    Returns
    -------
    bool
    """
    return any(f.name == "s_full" for f in dataclasses.fields(Wrinkle))


def _angle(d: np.ndarray) -> float:
    a = float(np.degrees(np.arctan2(d[1], d[0])))
    a = round((a + 90.0) % 180.0 - 90.0, 3)        # a line: (-90, 90]
    return 90.0 if a <= -90.0 else (0.0 if a == 0 else a)


def fields_from_compression(UV: np.ndarray, c: np.ndarray, t: np.ndarray,
                            options: InferOptions | None = None,
                            fallback: list | None = None, used: np.ndarray | None = None
                            ) -> list[FieldSpec]:
    """Two direction fields from per-vertex compression and wrinkle directions.

    Parameters
    ----------
    UV : (n, 2) float ndarray
        Texture coordinates.
    c : (n,) float ndarray
        Largest compression at each vertex.
    t : (n, 2) float ndarray
        The unit UV wrinkle (least compressed) direction there.
    options : InferOptions, optional
        Threshold, magnitudes, crossing, vector count.
    fallback : list of (n, 2) ndarray, optional
        The scene's own fields at the vertices, used where nothing compresses
        (default +u at ``m_min``).
    used : (n,) bool ndarray, optional
        Vertices in a triangle (others are never chosen).

    Returns
    -------
    list of FieldSpec
        Field 1 (along the furrows) and field 2 (crossing it), ``kind = "line"``,
        the vectors given at ``vertex`` ids on a grid of ``vectors`` x ``vectors``
        cells of texture space (the vertex nearest each cell's centre).
    """
    o = InferOptions() if options is None else options
    UV = np.asarray(UV, dtype=np.float64)
    n = len(UV)
    ok = np.ones(n, bool) if used is None else np.asarray(used, bool)
    lo, hi = UV[ok].min(axis=0), UV[ok].max(axis=0)
    k = o.vectors
    cells = np.floor((UV - lo) / np.maximum(hi - lo, 1e-12) * k).clip(0, k - 1).astype(int)
    centre = lo + (cells + 0.5) / k * (hi - lo)
    dist = np.linalg.norm(UV - centre, axis=1)
    key = cells[:, 0] * k + cells[:, 1]
    picked = []
    for cell in np.unique(key[ok]):
        ids = np.flatnonzero(ok & (key == cell))
        picked.append(int(ids[np.argmin(dist[ids])]))
    f1, f2 = [], []
    rot = np.radians(o.cross_angle)
    R = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]])
    for v in picked:
        if c[v] >= o.threshold:
            d = t[v]
            m = o.m_min + (o.m_max - o.m_min) * min(c[v] / o.c_full, 1.0)
        elif fallback:
            x = np.asarray(fallback[0][v], dtype=np.float64)
            m = float(np.clip(np.linalg.norm(x), 0.0, 1.0))
            d = x / np.linalg.norm(x) if m > 0 else np.array([1.0, 0.0])
            m = max(m, 1e-3)
        else:
            d, m = np.array([1.0, 0.0]), o.m_min
        m = round(float(np.clip(m, 0.0, 1.0)), 4)
        f1.append(DirectionVector(vertex=v, angle=_angle(d), magnitude=m))
        if c[v] < o.threshold and fallback and len(fallback) > 1:
            x = np.asarray(fallback[1][v], dtype=np.float64)
            m2 = float(np.clip(np.linalg.norm(x), 1e-3, 1.0))
            d2 = x / np.linalg.norm(x) if np.linalg.norm(x) > 0 else R @ d
        else:
            d2, m2 = R @ d, m * o.cross_ratio
        f2.append(DirectionVector(vertex=v, angle=_angle(d2), magnitude=round(float(m2), 4)))
    return [FieldSpec(name="inferred: along the furrows", kind="line", vectors=f1),
            FieldSpec(name="inferred: crossing", kind="line", vectors=f2)]


def weld_of(V: np.ndarray) -> np.ndarray:
    """The welded vertex of each vertex: copies at one position (a UV seam's) share one.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Positions (the rest surface's: the copies of a seam vertex coincide).

    Returns
    -------
    (n,) int64 ndarray
        Indices into the distinct positions (``np.unique`` of the rows).
    """
    _, inv = np.unique(np.asarray(V, dtype=np.float64), axis=0, return_inverse=True)
    return np.asarray(inv, dtype=np.int64).reshape(-1)


def mean_curvature(V: np.ndarray, F: np.ndarray, weld: np.ndarray | None = None) -> np.ndarray:
    """Signed mean curvature per vertex, 1/mm (positive where the surface bulges outward).

    ``H n = -1/2 M^-1 L X`` (cotangent Laplacian L, Voronoi mass M), read along
    the outward vertex normal n; boundary vertices get 0. A mesh split at its
    UV seams (an atlas: every chart's rim an open edge) is welded first, so the
    curvature is the surface's and only its real boundary gets 0.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    weld : (n,) int ndarray, optional
        The welded vertex of each vertex (:func:`weld_of` of the rest positions;
        default that of ``V``).

    Returns
    -------
    (n,) float64 ndarray
        1/mm.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    w = weld_of(V) if weld is None else np.asarray(weld, dtype=np.int64)
    k = int(w.max()) + 1 if len(w) else 0
    if k < len(V):
        Vw = np.zeros((k, 3))
        Vw[w] = V
        Fw = w[F]
        Fw = Fw[(Fw[:, 0] != Fw[:, 1]) & (Fw[:, 1] != Fw[:, 2]) & (Fw[:, 2] != Fw[:, 0])]
        return _mean_curvature(Vw, Fw)[w]
    return _mean_curvature(V, F)


def _mean_curvature(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    import igl

    from skinwrinkles.mesh.geometry import vertex_normals
    L = igl.cotmatrix(V, F)
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    Hn = -0.5 * (L @ V) / np.maximum(M, 1e-300)[:, None]
    H = np.einsum("ij,ij->i", Hn, vertex_normals(V, F))
    border = np.zeros(len(V), bool)
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    u, cnt = np.unique(E, axis=0, return_counts=True)
    border[u[cnt == 1].ravel()] = True
    H[border] = 0.0
    return H


def fold_of(V: np.ndarray, F: np.ndarray, poses: np.ndarray, pose_of: np.ndarray) -> np.ndarray:
    """How much the skin bends inward, per vertex, in a chosen pose: ``H_rest - H_pose``.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Rest positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    poses : (p, n, 3) float ndarray
        Deformed positions, mm.
    pose_of : (n,) int ndarray
        The pose to read at each vertex (its largest compression).

    Returns
    -------
    (n,) float64 ndarray
        1/mm; positive where the pose's surface is more concave than the rest's.
    """
    w = weld_of(V)
    H0 = mean_curvature(V, F, w)
    out = np.zeros(len(V))
    for k in np.unique(pose_of):
        sel = pose_of == k
        out[sel] = (H0 - mean_curvature(poses[k], F, w))[sel]
    return out


def _largest(c: np.ndarray, w: np.ndarray | None) -> np.ndarray:
    """(p, k) compression -> (k,) its largest over the poses of nonzero weight."""
    return (c if w is None else c * (w[:, None] > 0)).max(axis=0)


def infer(V: np.ndarray, F: np.ndarray, UV: np.ndarray, poses, options: InferOptions | None = None,
          rest_pose: int | None = None, fallback_fields: list | None = None,
          wrap_u: bool = False, weights=None) -> InferResult:
    """Direction fields and large wrinkles from the compression of deformed poses.

    Parameters
    ----------
    V : (n, 3) float array_like
        Rest positions, mm.
    F : (m, 3) int array_like
        Triangles.
    UV : (n, 2) float array_like
        The rest mesh's texture map ([0, 1]^2, v up).
    poses : (p, n, 3) float array_like, or list of (n, 3)
        Deformed positions of the same topology, mm.
    options : InferOptions, optional
        Thresholds, wavelength, fitting (defaults if None).
    rest_pose : int, optional
        The pose that is the animation's rest: where it is already compressed
        a wrinkle gets r > 0 (default none: r = 0, wrinkles only in motion).
    fallback_fields : list of (n, 2) ndarray, optional
        The scene's own fields, used where nothing compresses.
    wrap_u : bool
        u is periodic (a cylindrical map; the tracing itself does not wrap).
    weights : (p,) array_like, optional
        0 for poses that only give the rest compression (left out of the maximum).

    Returns
    -------
    InferResult
        The fields, the wrinkles (with their Bezier pieces, polylines, d, w,
        r, s_full and pose) and the compression per pose.

    Raises
    ------
    ArgumentError
        (a ValueError) arrays of the wrong shape, NaN or infinity.

    Examples
    --------
    A flat 40 mm square squeezed by 20 % along v: one family of furrows along u.

    >>> import numpy as np
    >>> n = 21
    >>> x, y = np.meshgrid(np.linspace(0, 40, n), np.linspace(0, 40, n))
    >>> V = np.stack([x.ravel(), y.ravel(), 0 * x.ravel()], 1)
    >>> i = np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]
    >>> F = np.concatenate([np.stack([i, i + 1, i + n + 1], -1).reshape(-1, 3),
    ...                     np.stack([i, i + n + 1, i + n], -1).reshape(-1, 3)])
    >>> pose = V * [1.0, 0.8, 1.0]
    >>> res = infer(V, F, V[:, :2] / 40, [pose], InferOptions(grid=128))
    >>> len(res.wrinkles) > 0, res.fields[0].vectors[0].angle
    (True, 0.0)
    """
    o = InferOptions() if options is None else options
    o.validate()
    t0 = time.perf_counter()
    V = check_V(V)
    F = check_F(F, len(V))
    UV = check_array(UV, "UV", (len(V), 2))
    P = check_poses(V, poses)
    sec = {}
    G0 = triangle_metrics(V, F, UV, wrap_u)
    Gp = triangle_metrics(P, F, UV, wrap_u)
    comp = compression_from_metrics(G0, Gp)
    Gv0 = to_vertices(G0, V, F)
    Gvp = to_vertices(Gp, V, F)
    vcomp = compression_from_metrics(Gv0, Gvp)
    vc = vcomp.compression
    w = None if weights is None else np.asarray(weights, dtype=np.float64)
    vcm = vc * (w[:, None] > 0) if w is not None else vc
    kv = np.argmax(vcm, axis=0)
    idx = np.arange(len(V))
    sec["compression"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    used = np.zeros(len(V), bool)
    used[F.ravel()] = True
    fields = fields_from_compression(UV, vcm[kv, idx], vcomp.wrinkle_direction[kv, idx], o,
                                     fallback_fields, used)
    sec["fields"] = time.perf_counter() - t1

    t2 = time.perf_counter()
    fold = fold_of(V, F, P, kv) if o.fold else None
    grid = compression_grid(UV, F, Gv0, Gvp, size=o.grid, rest_pose=rest_pose,
                            smooth_mm=o.smooth, weights=w, fold=fold, wrap_u=wrap_u,
                            triangle_c=_largest(comp.compression, w) if o.hysteresis else None)
    sec["grid"] = time.perf_counter() - t2
    t2 = time.perf_counter()
    # a map split at its seams (an atlas, a part's charts): curves go on across them
    w_v = weld_of(V)
    seams = Seams(V, F, UV) if len(w_v) and w_v.max() + 1 < len(V) else None
    if seams is not None and not seams.twin:
        seams = None
    starts: list = []
    lines = trace_wrinkles(grid, o.threshold, o.wavelength, o.min_length * o.wavelength,
                           step_mm=min(0.5, o.wavelength / 8), max_lines=o.max_wrinkles,
                           seams=seams, pieces=starts, follow_field=o.follow_field)
    if 0 < o.short_wavelength < o.wavelength and len(lines) < o.max_wrinkles:
        lines += trace_wrinkles(grid, o.threshold, o.short_wavelength,
                                o.min_length * o.short_wavelength,
                                step_mm=min(0.5, o.short_wavelength / 8),
                                max_lines=o.max_wrinkles - len(lines), avoid=lines,
                                avoid_mm=0.5 * o.wavelength, seams=seams, pieces=starts,
                                follow_field=o.follow_field)
    sec["tracing"] = time.perf_counter() - t2

    t3 = time.perf_counter()
    from skinwrinkles.texture.raster import sample_image
    out = []
    for k, pts in enumerate(lines):
        W = grid.metric(pts)
        cut = list(starts[k]) + [len(pts)]
        pieces = np.stack([C for a, b in zip(cut[:-1], cut[1:]) if b - a >= 2
                           for C in fit_beziers(pts[a:b], W[a:b], o.tolerance)])
        c_line = sample_image(grid.c, pts)
        c_mean = float(np.nanmean(c_line))
        rest = float(np.nanmean(sample_image(grid.rest_c, pts))) if rest_pose is not None else 0.0
        ii = np.clip(((1.0 - pts[:, 1]) * grid.size).astype(int), 0, grid.size - 1)
        jj = np.clip((pts[:, 0] * grid.size).astype(int), 0, grid.size - 1)
        pp = grid.pose[ii, jj]
        pp = pp[pp >= 0]
        pose = int(np.bincount(pp).argmax()) if len(pp) else 0
        frac = min(c_mean / o.c_full, 1.0)
        depth = o.depth_scale * o.wavelength * np.sqrt(max(c_mean, 0.0)) / np.pi
        width = o.wavelength / 4.0 * (0.5 + 0.5 * frac)
        out.append(InferredWrinkle(
            name=f"inferred{k + 1}", control_points_uv=pieces, polyline_uv=pts,
            polyline=surface_points(grid, pts, V, F, UV), depth=float(max(depth, 1e-3)),
            width=float(width), r=float(np.clip(rest / max(c_mean, 1e-12), 0.0, 1.0)),
            s_full=float(round(max(c_mean, 1e-3), 4)), pose=pose, compression=c_mean))
    sec["fitting"] = time.perf_counter() - t3
    sec["total"] = time.perf_counter() - t0
    return InferResult(fields=fields, wrinkles=out, compression=comp, vertex_compression=vc,
                       vertex_direction=vcomp.compression_direction, grid=grid, seconds=sec)
