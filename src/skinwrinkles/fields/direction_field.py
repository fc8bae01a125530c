"""Direction fields: the user's direction vectors interpolated over the mesh (Section 5.1).

"The user first specifies direction vectors at several vertices ... Next,
direction vectors at the rest of the vertices are interpolated from these
vectors. For interpolation, again we minimize the [harmonic] energy ... with
the vertices fixed." Each vector lives in texture space: its direction is the
furrows' direction in the texture, its length is the magnitude m in [0, 1]
that sets the wrinkles' character (Equation 1). The two components are
interpolated separately by the cotangent Laplacian of the 3D mesh with the
given vertices as Dirichlet conditions, so the field is smooth over the skin
(not over the texture) and equals the given vectors exactly where they are
given. Where neighbouring constraints point opposite ways the interpolated
vectors shrink (their average is short): give the vectors of one furrow family
consistent signs (a furrow is drawn both ways, d and -d, so the sign of a
vector carries no other meaning). Interpolated lengths are clipped to 1
(negative cotangent weights can overshoot the largest given magnitude slightly).

In a scene, each ``[[field]]`` table is one family with its ``[[field.vectors]]``::

    [[field]]
    name = "family 1"
    [[field.vectors]]
    near_uv = [0.5, 0.6]     # or vertex = 123, or near_point = [x, y, z] (mm)
    angle = 45.0             # degrees counter-clockwise from +u; or direction = [1, 1]
    magnitude = 0.5
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from skinwrinkles.core.errors import SceneError
from skinwrinkles.core.params import param

__all__ = ["DirectionVector", "FieldSpec", "DirectionFieldError", "interpolate_direction_field",
           "resolve_vectors", "fields_from_specs", "dirichlet_energy"]


@dataclass
class DirectionVector:
    """One ``[[field.vectors]]`` entry: a direction and magnitude at one vertex.

    The vertex is given by exactly one of ``vertex`` (an index), ``near_point``
    (the vertex nearest to a 3D point, mm) or ``near_uv`` (the vertex nearest to
    a texture-space point of this scene's map); the direction by exactly one of
    ``direction`` (2 floats in texture space, normalised on use) or ``angle``
    (degrees counter-clockwise from +u).
    """

    vertex: int = param(-1, lo=-1, doc="vertex index (-1: use near_point or near_uv).")
    near_point: list[float] = param([], doc="3D point (mm); the nearest vertex is used.")
    near_uv: list[float] = param([], lo=0.0, hi=1.0,
                                 doc="texture-space point; the nearest mapped vertex is used.")
    direction: list[float] = param([], doc="texture-space direction (2 floats), normalised.")
    angle: float | None = param(None, lo=-360.0, hi=360.0,
                                doc="direction as degrees counter-clockwise from +u.")
    magnitude: float = param(0.5, lo=0.0, hi=1.0,
                             doc="the magnitude m in [0, 1]: longer, deeper, straighter "
                                 "furrows as it grows.")

    def validate(self) -> None:
        where = (self.vertex >= 0) + bool(self.near_point) + bool(self.near_uv)
        if where != 1:
            raise ValueError("give exactly one of vertex, near_point and near_uv")
        if self.near_point and len(self.near_point) != 3:
            raise ValueError("near_point must be 3 numbers (mm)")
        if self.near_uv and len(self.near_uv) != 2:
            raise ValueError("near_uv must be 2 numbers in [0, 1]")
        if bool(self.direction) == (self.angle is not None):
            raise ValueError("give exactly one of direction and angle")
        if self.direction:
            if len(self.direction) != 2:
                raise ValueError("direction must be 2 numbers (texture-space u, v)")
            if np.hypot(*self.direction) == 0:
                raise ValueError("direction must not be the zero vector")
        if not 0.0 <= self.magnitude <= 1.0:
            raise ValueError(f"magnitude {self.magnitude} is outside [0, 1]")

    def vector(self) -> np.ndarray:
        """The texture-space vector: unit direction times magnitude, (2,)."""
        if self.direction:
            d = np.asarray(self.direction, dtype=np.float64)
            d = d / np.linalg.norm(d)
        else:
            a = np.radians(float(self.angle))
            d = np.array([np.cos(a), np.sin(a)])
        return self.magnitude * d


@dataclass
class FieldSpec:
    """One ``[[field]]`` table: a furrow family's direction vectors."""

    name: str = param("", doc="a name for messages and file names.")
    vectors: list[DirectionVector] = param([], doc="the [[field.vectors]] entries.")

    def validate(self) -> None:
        if not self.vectors:
            raise ValueError(f"field '{self.name}' has no [[field.vectors]] entries")


def _cot_laplacian(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    from skinwrinkles.texture.space import cotangent_matrix as lap
    return lap(V, F)


def dirichlet_energy(V: np.ndarray, F: np.ndarray, X: np.ndarray) -> float:
    """The harmonic (Dirichlet) energy sum_k x_k^T (-L) x_k of a per-vertex field.

    Parameters
    ----------
    V : (n, 3), F : (m, 3), X : (n,) or (n, k)
    """
    L = _cot_laplacian(np.asarray(V, float), np.asarray(F, np.int64))
    X = np.asarray(X, dtype=np.float64).reshape(len(V), -1)
    return float(-np.einsum("ik,ik->", X, L @ X))


def interpolate_direction_field(V: np.ndarray, F: np.ndarray, fixed_ids, fixed_vectors,
                                source: str | None = None, place: str | None = None
                                ) -> np.ndarray:
    """Harmonic interpolation of direction vectors given at a few vertices.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    fixed_ids : (k,) int, the vertices with a given vector (repeats must agree)
    fixed_vectors : (k, 2) float, texture-space vectors of length (magnitude) <= 1

    Returns
    -------
    (n, 2) float64: the given vectors at ``fixed_ids`` exactly; elsewhere the
    minimiser of the cotangent (Eck et al.) energy, lengths clipped to 1;
    zero at vertices in no triangle.

    Raises
    ------
    SceneError (a ValueError too)
        No constraints, an index out of range, conflicting repeats, a
        non-finite vector, a magnitude outside [0, 1], all vectors zero, or a
        connected part of the mesh with no given vector.
    """
    from skinwrinkles.mesh.geometry import used_vertices, vertex_components
    from skinwrinkles.texture.space import dirichlet_solve

    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    ids = np.asarray(fixed_ids).reshape(-1)
    vec = np.asarray(fixed_vectors, dtype=np.float64).reshape(-1, 2)

    def bad(problem: str, fix: str) -> DirectionFieldError:
        return DirectionFieldError(problem, file=source, place=place, fix=fix)

    if len(ids) == 0:
        raise bad("no direction vectors are given", "add [[field.vectors]] entries")
    if len(ids) != len(vec):
        raise bad(f"{len(ids)} vertex ids but {len(vec)} vectors", "give one vector per id")
    if not np.issubdtype(ids.dtype, np.integer):
        raise bad("vertex ids must be integers", "give whole-number vertex ids")
    ids = ids.astype(np.int64)
    out_of = (ids < 0) | (ids >= n)
    if out_of.any():
        raise bad(f"vertex {int(ids[out_of][0])} is out of range 0..{n - 1}",
                  f"use a vertex index below {n}")
    if not np.all(np.isfinite(vec)):
        raise bad("a direction vector is not finite", "give finite numbers")
    mag = np.linalg.norm(vec, axis=1)
    if (mag > 1.0 + 1e-9).any():
        raise bad(f"magnitude {mag.max():.3g} is outside [0, 1]",
                  "give magnitudes between 0 and 1")
    if not (mag > 0).any():
        raise bad("every direction vector is zero", "give at least one non-zero magnitude")
    order = np.argsort(ids, kind="stable")
    sid, svec = ids[order], vec[order]
    same = sid[1:] == sid[:-1]
    if same.any() and not np.allclose(svec[1:][same], svec[:-1][same]):
        raise bad(f"vertex {int(sid[1:][same][0])} is given two different vectors",
                  "give each vertex one vector")
    used = used_vertices(F, n)
    ncomp, lab = vertex_components(F, n)
    fixed = np.zeros(n, dtype=bool)
    fixed[ids] = True
    missing = np.setdiff1d(np.unique(lab[used]), np.unique(lab[ids]))
    if len(missing):
        first = int(np.flatnonzero(lab == missing[0])[0])
        raise bad(f"{len(missing)} connected part(s) of the mesh have no direction vector "
                  f"(first: the part of vertex {first})",
                  "give each part of the mesh at least one vector")
    values = np.zeros((n, 2))
    values[ids] = vec
    fixed_all = fixed | ~used  # vertices in no triangle stay zero
    L = _cot_laplacian(V, F)
    X = dirichlet_solve(L, fixed_all, values)
    free = ~fixed_all
    norm = np.linalg.norm(X[free], axis=1)
    over = norm > 1.0
    if over.any():
        X[np.flatnonzero(free)[over]] /= norm[over, None]
    return X


class DirectionFieldError(SceneError, ValueError):
    """A bad direction-field constraint: a scene error that is also a ValueError."""


def resolve_vectors(spec: FieldSpec, V: np.ndarray, uv: np.ndarray | None,
                    F: np.ndarray | None = None, source: str | None = None,
                    place: str | None = None, wrap_u: bool = False
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The vertex ids and texture-space vectors of a field's entries.

    ``near_point`` picks the nearest vertex in 3D, ``near_uv`` the nearest
    mapped vertex in texture space (only vertices of triangles ``F`` when F is
    given; with ``wrap_u`` u distances are taken round the seam).

    Returns
    -------
    ids : (k,) int64
    vectors : (k, 2) float64
    """
    V = np.asarray(V, dtype=np.float64)
    n = len(V)
    cand = np.arange(n) if F is None else np.unique(np.asarray(F, np.int64))
    ids, vecs = [], []
    base = place or f"field '{spec.name}'"
    for j, dv in enumerate(spec.vectors):
        where = f"{base}.vectors[{j}]"
        try:
            dv.validate()
        except ValueError as e:
            raise DirectionFieldError(str(e), file=source, place=where,
                              fix="see the [[field.vectors]] format in docs/scene.md") from None
        if dv.vertex >= 0:
            if dv.vertex >= n:
                raise DirectionFieldError(f"vertex {dv.vertex} is out of range 0..{n - 1}",
                                  file=source, place=f"{where}.vertex",
                                  fix=f"use a vertex index below {n}, or near_point / near_uv")
            i = dv.vertex
        elif dv.near_point:
            d = np.linalg.norm(V[cand] - np.asarray(dv.near_point, float), axis=1)
            i = int(cand[np.argmin(d)])
            size = float(np.linalg.norm(np.ptp(V[cand], axis=0)))
            if d.min() > size:   # off the part by more than its own size: a unit mistake
                raise DirectionFieldError(
                    f"near_point is {d.min():.4g} mm from the nearest vertex, farther than the "
                    f"part is across ({size:.4g} mm)", file=source, place=f"{where}.near_point",
                    fix="give the point in millimetres, on or near the part")
        else:
            if uv is None:
                raise DirectionFieldError("near_uv needs the texture-space map", file=source,
                                  place=f"{where}.near_uv", fix="map the mesh first")
            diff = np.asarray(uv, float)[cand] - np.asarray(dv.near_uv, float)
            if wrap_u:
                diff[:, 0] -= np.round(diff[:, 0])
            d = np.linalg.norm(diff, axis=1)
            i = int(cand[np.argmin(d)])
        ids.append(i)
        vecs.append(dv.vector())
    return np.asarray(ids, dtype=np.int64), np.asarray(vecs, dtype=np.float64).reshape(-1, 2)


def fields_from_specs(specs: list[FieldSpec], V: np.ndarray, F: np.ndarray,
                      uv: np.ndarray | None, source: str | None = None,
                      wrap_u: bool = False) -> list[np.ndarray]:
    """Interpolate every ``[[field]]`` of a scene: a list of (n, 2) fields.

    When two entries of one field pick the same vertex (near points that are
    close together), the later entry wins.
    """
    out = []
    for i, spec in enumerate(specs):
        place = f"field[{i}]" + (f" ('{spec.name}')" if spec.name else "")
        ids, vecs = resolve_vectors(spec, V, uv, F, source=source, place=place, wrap_u=wrap_u)
        _, last = np.unique(ids[::-1], return_index=True)
        keep = len(ids) - 1 - last
        out.append(interpolate_direction_field(V, F, ids[keep], vecs[keep],
                                               source=source, place=place))
    return out
