"""Reading and writing meshes: OBJ, PLY, STL, glTF and GLB.

OBJ and glTF/GLB are read as the file says (per-corner UVs, materials, groups,
nodes; :mod:`skinwrinkles.io.obj`, :mod:`skinwrinkles.io.gltf`); PLY and STL
through trimesh. Lengths are scaled from the file's unit to millimetres.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from skinwrinkles.core.checks import check_array, check_F, check_UV, check_V
from skinwrinkles.core.errors import MeshError, UsageError, check_regular_file
from skinwrinkles.core.resources import obj_load_bytes, require_memory
from skinwrinkles.core.units import mm_per
from skinwrinkles.mesh.mesh import Mesh, validate_mesh
from skinwrinkles.io.output import atomic_path

__all__ = ["load_mesh", "save_mesh", "write_obj", "obj_text", "FORMATS", "GLTF_LIMITS",
           "LOAD_BYTES_PER_FILE_BYTE", "SNIFF_BYTES", "MAX_LINE", "mesh_format"]

FORMATS = {".obj": "obj", ".ply": "ply", ".stl": "stl", ".gltf": "gltf", ".glb": "glb"}

OBJ_DIGITS = {"v": "%.8g", "vt": "%.8g", "vn": "%.6g"}
"""How every OBJ line is written: significant digits of positions, UVs and normals."""

SNIFF_BYTES = 4096
"""How much of a mesh file is read to tell what it is (never the whole file)."""

from skinwrinkles.io.obj import MAX_LINE  # noqa: E402 (the longest OBJ line read)

LOAD_BYTES_PER_FILE_BYTE = {".obj": 12, ".ply": 8, ".stl": 8, ".gltf": 8, ".glb": 6}
"""Peak memory of loading a mesh through trimesh, per byte of the file (measured by
``benchmarks/bench_estimates.py``, rounded up): checked before the file is read. A text
OBJ is checked against :func:`~skinwrinkles.core.resources.obj_load_bytes` instead (a
model fitted to measured peaks)."""

GLTF_LIMITS = {"nodes": 10_000, "depth": 64, "instances": 256}
"""A glTF's node graph is checked before loading: at most this many nodes, this deep a
hierarchy and this many mesh instances (a node graph may repeat a subtree: the paths
from the scene's roots to meshes are counted), so a hostile file cannot make loading
take minutes."""


def mesh_format(path: str | os.PathLike) -> str:
    """The extension that picks a mesh file's format: ``.obj`` also for ``.obj.gz``.

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    str
        The lower-case extension, e.g. ``'.obj'``, ``'.glb'``.

    Examples
    --------
    >>> mesh_format("head.OBJ.gz"), mesh_format("a.glb")
    ('.obj', '.glb')
    """
    name = Path(path).name.lower()
    if name.endswith(".obj.gz"):
        return ".obj"
    return Path(name).suffix


def load_mesh(path: str | os.PathLike, unit: str | None = None, validate: bool = True) -> Mesh:
    """Load a triangle mesh from OBJ (or .obj.gz), PLY, STL, glTF or GLB, as the file says.

    OBJ, glTF and GLB are read here (:mod:`skinwrinkles.io.obj`,
    :mod:`skinwrinkles.io.gltf`): per-corner UVs survive quads, n-gons and UV
    seams (``Mesh.FUV``), materials, groups, meshes and nodes become
    ``Mesh.groups``, and positions are welded. PLY and STL go through trimesh.

    Parameters
    ----------
    path : path-like
        The file. Its extension chooses the format.
    unit : {'mm', 'cm', 'dm', 'm', 'in'}, optional
        The unit the file's coordinates are in; they are scaled to millimetres.
        Default: metres for glTF/GLB (its specification's unit), mm otherwise.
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
    path = Path(path)
    src = str(path)
    ext = mesh_format(path)
    if ext not in FORMATS:
        raise MeshError(f"unknown mesh format '{ext or '(none)'}'", file=src,
                        fix=f"use one of {', '.join(FORMATS)}")
    check_regular_file(path, MeshError, "mesh file", fix="check the path (relative paths in "
                       "a scene are relative to the scene file)")
    if path.stat().st_size == 0:
        raise MeshError("the file is empty", file=src, fix="export the mesh again")
    if unit is None:
        unit = "m" if ext in (".gltf", ".glb") else "mm"
    factor = mm_per(unit, src)
    size = path.stat().st_size
    gz = path.name.lower().endswith(".gz")
    if not gz:
        _sniff(path, ext)
    if ext in (".gltf", ".glb"):
        _check_gltf_nodes(path, ext)
    if ext == ".obj":
        from skinwrinkles.io.obj import check_obj_stream
        check_obj_stream(path)
    need = obj_load_bytes(size * (8 if gz else 1)) if ext == ".obj" else \
        LOAD_BYTES_PER_FILE_BYTE[ext] * size
    require_memory(need,
                   f"reading a {size / 2**20:,.0f} MiB {FORMATS[ext].upper()} file", file=src,
                   fix="decimate the mesh or free some memory")
    FUV, groups, info, warnings = None, {}, {}, []
    if ext in (".obj", ".gltf", ".glb"):
        if ext == ".obj":
            from skinwrinkles.io.obj import read_obj
            r = read_obj(path, factor)
        else:
            from skinwrinkles.io.gltf import read_gltf
            try:
                r = read_gltf(path, factor)
            except MeshError:
                raise
            except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
                raise MeshError(f"cannot be read as {FORMATS[ext].upper()} ({type(e).__name__}: "
                                f"{str(e)[:80]})", file=src,
                                fix="re-export it from the modelling tool") from None
            info = r.get("info", {})
        V, F, UV, FUV, groups = r["V"], r["F"], r["UV"], r["FUV"], r["groups"]
        warnings = list(r["warnings"])
        if len(F) == 0:
            raise MeshError("the file holds no triangles", file=src,
                            fix="export the surface with faces, not points or lines")
    else:
        import trimesh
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
    if validate:
        warnings += validate_mesh(V, F, source=src)
    return Mesh(V=V, F=F, UV=UV, unit=unit, source=src, warnings=warnings, FUV=FUV,
                groups=groups, info=info)


def _sniff(path: Path, ext: str) -> None:
    """Tell from the first :data:`SNIFF_BYTES` whether the file can be the format its name says."""
    src = str(path)
    with open(path, "rb") as fh:
        head = fh.read(SNIFF_BYTES)
    if ext == ".obj" and b"\x00" in head:
        raise MeshError("this is a binary file, not a text OBJ", file=src,
                        fix="export the mesh as Wavefront OBJ (text)")
    if ext == ".ply" and not head.startswith(b"ply"):
        raise MeshError("this is not a PLY file (it does not start with 'ply')", file=src,
                        place="header", fix="export the mesh as PLY again")
    if ext == ".glb":
        if len(head) < 12 or head[:4] != b"glTF":
            raise MeshError("this is not a GLB file (no 'glTF' header)", file=src,
                            place="header", fix="export the mesh as binary glTF (.glb) again")
        declared = int.from_bytes(head[8:12], "little")
        if declared != path.stat().st_size:
            raise MeshError(f"the header declares {declared:,} bytes but the file has "
                            f"{path.stat().st_size:,}", file=src, place="header",
                            fix="the file is cut off or damaged: export it again")
    if ext == ".gltf" and (b"\x00" in head or not head.lstrip().startswith(b"{")):
        raise MeshError("this is not a glTF file (JSON text starting with '{')", file=src,
                        place="header", fix="export the mesh as glTF again")


def _gltf_json(path: Path, ext: str) -> dict:
    """The JSON of a .gltf, or of a .glb's first chunk (read alone, not the whole file)."""
    import json
    src = str(path)
    try:
        with open(path, "rb") as fh:
            if ext == ".glb":
                fh.seek(12)
                hdr = fh.read(8)
                n = int.from_bytes(hdr[:4], "little") if len(hdr) == 8 else -1
                if len(hdr) < 8 or hdr[4:8] != b"JSON" or n <= 0 or 20 + n > path.stat().st_size:
                    raise MeshError("the GLB's first chunk is not its JSON", file=src,
                                    place="header", fix="export the mesh as .glb again")
                raw = fh.read(n)
            else:
                require_memory(8 * path.stat().st_size, "reading a glTF's JSON", file=src,
                               fix="embed fewer buffers: export as .glb")
                raw = fh.read()
        doc = json.loads(raw.decode("utf-8", "replace"))
    except (ValueError, RecursionError) as e:
        raise MeshError(f"its JSON cannot be read ({type(e).__name__}: {str(e)[:80]})",
                        file=src, fix="re-export it from the modelling tool") from None
    if not isinstance(doc, dict):
        raise MeshError("its JSON is not an object", file=src,
                        fix="re-export it from the modelling tool")
    return doc


def _check_gltf_nodes(path: Path, ext: str) -> None:
    """Refuse a node graph past :data:`GLTF_LIMITS` (count, depth, mesh instances) or with a
    cycle, before trimesh walks it (iteratively: a deep chain does not recurse here)."""
    src = str(path)
    doc = _gltf_json(path, ext)
    nodes = doc.get("nodes", [])
    if not isinstance(nodes, list):
        raise MeshError("'nodes' is not a list", file=src, place="nodes",
                        fix="re-export it from the modelling tool")
    lim = GLTF_LIMITS
    if len(nodes) > lim["nodes"]:
        raise MeshError(f"{len(nodes):,} nodes, more than the {lim['nodes']:,} read",
                        file=src, place="nodes", fix="merge the meshes into one and export again")
    kids: list[list[int]] = []
    for k, nd in enumerate(nodes):
        ch = nd.get("children", []) if isinstance(nd, dict) else []
        if not isinstance(ch, list) or not all(isinstance(c, int) and 0 <= c < len(nodes)
                                               for c in ch):
            raise MeshError("a child index is not a node", file=src, place=f"nodes[{k}]",
                            fix="re-export it from the modelling tool")
        kids.append(ch)
    # depth (longest path) and mesh instances (paths to meshes) per node, children first
    depth = [0] * len(nodes)
    inst = [0] * len(nodes)
    state = [0] * len(nodes)          # 0 new, 1 on the stack, 2 done
    for root in range(len(nodes)):
        if state[root]:
            continue
        stack = [(root, 0)]
        state[root] = 1
        while stack:
            k, i = stack[-1]
            if i < len(kids[k]):
                stack[-1] = (k, i + 1)
                c = kids[k][i]
                if state[c] == 1:
                    raise MeshError("the node graph has a cycle", file=src, place=f"nodes[{c}]",
                                    fix="re-export it from the modelling tool")
                if state[c] == 0:
                    state[c] = 1
                    stack.append((c, 0))
                continue
            stack.pop()
            state[k] = 2
            has_mesh = isinstance(nodes[k], dict) and "mesh" in nodes[k]
            depth[k] = 1 + max((depth[c] for c in kids[k]), default=0)
            inst[k] = min(int(has_mesh) + sum(inst[c] for c in kids[k]), 1 << 40)
            if depth[k] > lim["depth"]:
                raise MeshError(f"the node hierarchy is more than {lim['depth']} deep", file=src,
                                place=f"nodes[{k}]", fix="flatten the hierarchy and export again")
    scenes = doc.get("scenes", [])
    roots = set()
    for sc in scenes if isinstance(scenes, list) else []:
        for r in (sc.get("nodes", []) if isinstance(sc, dict) else []):
            if isinstance(r, int) and 0 <= r < len(nodes):
                roots.add(r)
    if not roots:
        child = {c for ch in kids for c in ch}
        roots = set(range(len(nodes))) - child
    total = sum(inst[r] for r in roots)
    if total > lim["instances"]:
        raise MeshError(f"the node graph places meshes {total:,} times, more than the "
                        f"{lim['instances']:,} read", file=src, place="nodes",
                        fix="merge the instances into one mesh and export again")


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

    Parameters
    ----------
    V : (n, 3) ndarray
        Vertices, written as given.
    F : (m, 3) ndarray of int
        Triangles (0-based; written 1-based).
    UV : (n, 2) ndarray, optional
        One texture coordinate per vertex (``vt``).
    N : (n, 3) ndarray, optional
        One unit normal per vertex (``vn``).
    mtllib : str, optional
        The material library to name (``mtllib``).
    material : str, optional
        The material the faces use (``o``/``usemtl``, smooth shading on).
    comment : str
        The first line's comment.

    Returns
    -------
    str
        The file's text.

    Examples
    --------
    >>> print(obj_text(np.eye(3), np.array([[0, 1, 2]])), end="")
    # skinwrinkles
    v 1 0 0
    v 0 1 0
    v 0 0 1
    f 1 2 3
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
