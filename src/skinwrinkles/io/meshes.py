"""Reading and writing meshes: OBJ, PLY, glTF and GLB, through trimesh.

Quads and polygons are triangulated, per-vertex UVs are kept when the file
has them, and lengths are scaled from the file's unit to millimetres.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from skinwrinkles.core.checks import check_array, check_F, check_UV, check_V
from skinwrinkles.core.errors import MeshError, UsageError, check_regular_file
from skinwrinkles.core.units import mm_per
from skinwrinkles.mesh.mesh import Mesh, validate_mesh
from skinwrinkles.io.output import atomic_path

__all__ = ["load_mesh", "save_mesh", "write_obj", "obj_text", "FORMATS"]

FORMATS = {".obj": "obj", ".ply": "ply", ".gltf": "gltf", ".glb": "glb"}

OBJ_DIGITS = {"v": "%.8g", "vt": "%.8g", "vn": "%.6g"}
"""How every OBJ line is written: significant digits of positions, UVs and normals."""


def load_mesh(path: str | os.PathLike, unit: str = "mm", validate: bool = True) -> Mesh:
    """Load a triangle mesh from OBJ, PLY, glTF or GLB.

    Parameters
    ----------
    path : path-like
        The file. Its extension chooses the format.
    unit : {'mm', 'cm', 'dm', 'm', 'in'}
        The unit the file's coordinates are in; they are scaled to millimetres.
    validate : bool
        Run :func:`~skinwrinkles.mesh.mesh.validate_mesh` (raises on unusable data).

    Returns
    -------
    Mesh

    Raises
    ------
    MeshError
        A missing, empty or malformed file, or a mesh that fails validation.
    """
    import trimesh

    path = Path(path)
    src = str(path)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise MeshError(f"unknown mesh format '{ext or '(none)'}'", file=src,
                        fix=f"use one of {', '.join(FORMATS)}")
    check_regular_file(path, MeshError, "mesh file", fix="check the path (relative paths in "
                       "a scene are relative to the scene file)")
    if path.stat().st_size == 0:
        raise MeshError("the file is empty", file=src, fix="export the mesh again")
    factor = mm_per(unit, src)
    if ext == ".obj":
        head = path.read_bytes()[:4096]
        if b"\x00" in head:
            raise MeshError("this is a binary file, not a text OBJ", file=src,
                            fix="export the mesh as Wavefront OBJ (text)")
        _check_obj_text(path)
    try:
        loaded = trimesh.load(src, force="mesh", process=False, maintain_order=True)
    except Exception as e:
        raise MeshError(f"cannot be read as {FORMATS[ext].upper()} ({type(e).__name__}: {e})",
                        file=src, fix="re-export it from the modelling tool") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError("the file holds no triangles", file=src,
                        fix="export the surface with faces, not points or lines")
    V = np.asarray(loaded.vertices, dtype=np.float64) * factor
    F = np.asarray(loaded.faces, dtype=np.int64)
    if ext == ".ply":
        _check_ply_counts(path, len(V), len(F))
    UV = None
    visual = getattr(loaded, "visual", None)
    uv = getattr(visual, "uv", None)
    if uv is not None:
        uv = np.asarray(uv, dtype=np.float64)
        if uv.ndim == 2 and uv.shape[1] >= 2 and len(uv) == len(V):
            UV = uv[:, :2].copy()
    warnings = validate_mesh(V, F, source=src) if validate else []
    return Mesh(V=V, F=F, UV=UV, unit=unit, source=src, warnings=warnings)


def _check_ply_counts(path: Path, n_vertices: int, n_faces: int) -> None:
    """Catch what trimesh silently drops from a PLY: a cut-off file, faces of 1 or 2 corners."""
    with open(path, "rb") as fh:
        head = fh.read(65536)
    end = head.find(b"end_header")
    if end < 0:
        return
    declared = {}
    for line in head[:end].decode("ascii", "replace").splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element" and parts[2].isdigit():
            declared[parts[1]] = int(parts[2])
    nv, nf = declared.get("vertex"), declared.get("face")
    if nv is not None and nv != n_vertices:
        raise MeshError(f"the header declares {nv} vertices but {n_vertices} could be read",
                        file=str(path), place="header", fix="the file is cut off or damaged: "
                        "export it again")
    if nf is not None and n_faces < nf:
        raise MeshError(f"the header declares {nf} faces but only {n_faces} triangles could be "
                        "read", file=str(path), place="header",
                        fix="the file is cut off, or has faces of fewer than 3 corners: "
                            "export it again")


def _check_obj_text(path: Path) -> None:
    """Catch what trimesh silently drops: faces of fewer than 3 corners, bad numbers."""
    src = str(path)
    nv = 0
    with open(path, "r", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                try:
                    [float(x) for x in parts[1:4]]
                except ValueError:
                    raise MeshError(f"vertex line '{line.strip()[:40]}' is not numeric", file=src,
                                    place=f"line {lineno}", fix="repair or re-export the file") from None
                if len(parts) < 4:
                    raise MeshError("a vertex needs three coordinates", file=src,
                                    place=f"line {lineno}", fix="repair or re-export the file")
                nv += 1
            elif parts[0] == "vt":
                try:
                    [float(x) for x in parts[1:3]]
                except ValueError:
                    raise MeshError(f"texture coordinate line '{line.strip()[:40]}' is not "
                                    "numeric", file=src, place=f"line {lineno}",
                                    fix="repair or re-export the file") from None
            elif parts[0] == "f":
                if len(parts) < 4:
                    raise MeshError(f"a face with {len(parts) - 1} corner(s)", file=src,
                                    place=f"line {lineno}",
                                    fix="faces need at least 3 corners; remove points and lines")
                for tok in parts[1:]:
                    try:
                        idx = int(tok.split("/")[0])
                    except ValueError:
                        raise MeshError(f"face index '{tok}' is not an integer", file=src,
                                        place=f"line {lineno}", fix="repair or re-export the file") from None
                    if idx == 0 or idx > nv or idx < -nv:
                        raise MeshError(f"face index {idx} is out of range (vertices so far: {nv})",
                                        file=src, place=f"line {lineno}",
                                        fix="re-export the mesh; its face indices are out of range")


def save_mesh(path: str | os.PathLike, V: np.ndarray, F: np.ndarray,
              UV: np.ndarray | None = None, N: np.ndarray | None = None,
              unit: str = "mm") -> Path:
    """Save a triangle mesh to OBJ, PLY, glTF or GLB, atomically.

    Coordinates are written in ``unit`` (scaled from millimetres). UVs and
    normals are written when given.

    Parameters
    ----------
    path : str or PathLike
        The file; its extension picks the format (.obj, .ply, .gltf, .glb).
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray, optional
        Texture coordinates, texture space.
    N : (n, 3) float ndarray, optional
        Vertex normals (unit).
    unit : {'mm', 'cm', 'dm', 'm', 'in'}
        The unit written to the file.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ArgumentError
        (a ValueError naming the argument) for arrays of the wrong shape, NaN
        or indices out of range; UsageError for an unknown format or unit.
    """
    V = check_V(V)
    F = check_F(F, len(V))
    UV = None if UV is None else check_UV(UV, len(V))
    N = None if N is None else check_array(N, "N", (len(V), 3))
    import trimesh

    path = Path(path)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise UsageError(f"unknown mesh format '{ext or '(none)'}'", file=str(path),
                         fix=f"use one of {', '.join(FORMATS)}")
    factor = mm_per(unit, str(path))
    if ext == ".obj":
        return write_obj(path, V, F, UV, N, unit=unit)
    with atomic_path(path) as tmp:
        visual = trimesh.visual.TextureVisuals(uv=np.asarray(UV)) if UV is not None else None
        tm = trimesh.Trimesh(vertices=np.asarray(V) / factor, faces=np.asarray(F),
                             vertex_normals=N, visual=visual, process=False)
        tm.export(str(tmp), file_type=FORMATS[ext])
    return path


def _rows(tag: str, a: np.ndarray, fmt: str) -> str:
    """Lines ``tag a0 a1 ...``, formatted in one vectorised pass (per-frame meshes are big)."""
    if len(a) == 0:
        return ""
    line = tag + (" " + fmt) * a.shape[1] + "\n"
    return (line * len(a)) % tuple(a.ravel().tolist())


def write_obj(path: str | os.PathLike, V: np.ndarray, F: np.ndarray,
              UV: np.ndarray | None = None, N: np.ndarray | None = None, unit: str = "mm",
              mtllib: str | None = None, material: str | None = None,
              comment: str = "skinwrinkles") -> Path:
    """Write a Wavefront OBJ, atomically: the one OBJ writer (meshes and exports).

    Parameters
    ----------
    path : path-like
        The ``.obj`` to write.
    V : (n, 3) ndarray, mm
        Vertices; written in ``unit``.
    F : (m, 3) ndarray of int
        Triangles (0-based).
    UV : (n, 2) ndarray, optional
        One texture coordinate per vertex (``vt``).
    N : (n, 3) ndarray, optional
        One unit normal per vertex (``vn``).
    unit : str
        A unit of :data:`skinwrinkles.core.units.UNIT_TO_MM`.
    mtllib, material : str, optional
        The material library to name (``mtllib``) and the material the faces use
        (``o``/``usemtl``, smooth shading on).
    comment : str
        The first line's comment.

    Returns
    -------
    Path
    """
    path = Path(path)
    text = obj_text(np.asarray(V, dtype=np.float64) / mm_per(unit, str(path)), F, UV, N,
                    mtllib=mtllib, material=material, comment=comment)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


def obj_text(V: np.ndarray, F: np.ndarray, UV: np.ndarray | None = None,
             N: np.ndarray | None = None, mtllib: str | None = None,
             material: str | None = None, comment: str = "skinwrinkles") -> str:
    """Wavefront OBJ text: one vt and vn per vertex when given, faces v/vt/vn.

    Numbers as :data:`OBJ_DIGITS`; coordinates as given (no unit scaling).
    """
    parts = [f"# {comment}\n"]
    if mtllib is not None:
        parts.append(f"mtllib {mtllib}\n")
    if material is not None:
        parts.append(f"o {material}\n")
    parts.append(_rows("v", np.asarray(V, dtype=np.float64), OBJ_DIGITS["v"]))
    if UV is not None:
        parts.append(_rows("vt", np.asarray(UV, dtype=np.float64), OBJ_DIGITS["vt"]))
    if N is not None:
        parts.append(_rows("vn", np.asarray(N, dtype=np.float64), OBJ_DIGITS["vn"]))
    if material is not None:
        parts.append(f"usemtl {material}\ns 1\n")
    f = np.asarray(F, dtype=np.int64) + 1
    if UV is not None and N is not None:
        parts.append(_faces(f, "{0}/{0}/{0}"))
    elif UV is not None:
        parts.append(_faces(f, "{0}/{0}"))
    elif N is not None:
        parts.append(_faces(f, "{0}//{0}"))
    else:
        parts.append(_rows("f", f, "%d"))
    return "".join(parts)


def _faces(f: np.ndarray, corner: str) -> str:
    """Face lines whose corners repeat the vertex index (``1/1/1``), vectorised."""
    fmt = corner.replace("{0}", "%d")
    n = fmt.count("%d")
    line = "f " + " ".join([fmt] * 3) + "\n"
    return (line * len(f)) % tuple(np.repeat(f, n, axis=1).ravel().tolist())
