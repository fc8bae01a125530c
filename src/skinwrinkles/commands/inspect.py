"""``skinwrinkles inspect FILE``: what a mesh file holds, for ``part.select``.

Materials, groups, objects, meshes and nodes (each with its triangle and vertex
counts, UV islands and UDIM tiles), the whole file's counts, its UV seams,
morph targets and skins; as text or ``--json``.
"""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["add_arguments", "run", "inspect_mesh"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``skinwrinkles inspect`` to its parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser (the command line builds it).
    """
    parser.add_argument("file", help="the mesh file (OBJ, .obj.gz, PLY, STL, glTF, GLB)")
    parser.add_argument("--unit", default=None,
                        help="the file's unit (default: metres for glTF, mm otherwise)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")


def _uv_stats(mesh, faces: np.ndarray) -> dict:
    """UV islands and UDIM tiles of some triangles of ``mesh``."""
    from skinwrinkles.mesh.geometry import split_at_seams, vertex_components
    if mesh.UV is None or len(faces) == 0:
        return {"uv_islands": 0, "udim_tiles": []}
    F = mesh.F[faces]
    if mesh.FUV is not None:
        Fs, vertex_of, uv_of = split_at_seams(F, mesh.FUV[faces])
        uv = mesh.UV[uv_of]
    else:
        used, inv = np.unique(F, return_inverse=True)
        Fs, uv = inv.reshape(F.shape), mesh.UV[used]
    n, lab = vertex_components(Fs, len(uv))
    islands = len(np.unique(lab[Fs[:, 0]]))
    c = uv[Fs].mean(axis=1)                          # a triangle's tile: its centroid's
    ok = (c >= 0).all(axis=1) & (c[:, 0] < 10)
    tiles = sorted({1001 + int(a) + 10 * int(b) for a, b in np.floor(c[ok]).astype(int)})
    out = {"uv_islands": int(islands), "udim_tiles": tiles}
    if (~ok).any():
        out["triangles_outside_tiles"] = int((~ok).sum())
    return out


def inspect_mesh(path, unit: str | None = None) -> dict:
    """What a mesh file holds, as :func:`run` prints it.

    Parameters
    ----------
    path : path-like
        The mesh file.
    unit : str, optional
        Its unit (default: metres for glTF/GLB, mm otherwise).

    Returns
    -------
    dict
        ``file``, ``vertices``, ``triangles``, ``uv`` (``per_corner`` or
        ``per_vertex`` or None), ``uv_seam_vertices``, ``uv_islands``,
        ``udim_tiles``, ``parts`` (one dict per selectable name: ``select``,
        ``triangles``, ``vertices``, ``uv_islands``, ``udim_tiles``),
        ``morph_targets``, ``skins``.
    """
    from skinwrinkles.io.meshes import load_mesh
    from skinwrinkles.mesh.geometry import split_at_seams
    m = load_mesh(path, unit=unit, validate=False)
    out = {"file": str(path), "unit": m.unit, "vertices": int(m.n_vertices),
           "triangles": int(m.n_faces),
           "uv": None if m.UV is None else ("per_corner" if m.has_seams else "per_vertex")}
    seam = 0
    if m.has_seams:
        _, vertex_of, _ = split_at_seams(m.F, m.FUV)
        seam = int((np.bincount(vertex_of, minlength=m.n_vertices) > 1).sum())
    out["uv_seam_vertices"] = seam
    out.update(_uv_stats(m, np.arange(m.n_faces)))
    parts = []
    for key in sorted(m.groups, key=lambda k: (k.split(":")[0], k)):
        f = m.groups[key]
        row = {"select": key, "triangles": int(len(f)),
               "vertices": int(len(np.unique(m.F[f])))}
        row.update(_uv_stats(m, f))
        parts.append(row)
    out["parts"] = parts
    out["morph_targets"] = m.info.get("morph_targets", {})
    out["skins"] = int(m.info.get("skins", 0))
    out["warnings"] = list(m.warnings)
    return out


def run(args: argparse.Namespace) -> int:
    """Print what a mesh file holds: its selectable parts and their UV layout.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (see :func:`add_arguments`).

    Returns
    -------
    int
        Exit code: 0 on success (a user error raises, and the command line prints it as
        one line).
    """
    r = inspect_mesh(args.file, args.unit)
    if args.json:
        import json
        print(json.dumps(r, indent=2))
        return 0
    tiles = lambda t: ", ".join(map(str, t)) or "-"  # noqa: E731
    print(f"{r['file']}: {r['vertices']:,} vertices, {r['triangles']:,} triangles "
          f"(unit {r['unit']})")
    uv = {"per_corner": f"per corner, {r['uv_seam_vertices']:,} seam vertices",
          "per_vertex": "per vertex, no seams", None: "none"}[r["uv"]]
    print(f"  UVs: {uv}; {r['uv_islands']} island(s); UDIM tiles {tiles(r['udim_tiles'])}")
    if r["parts"]:
        print(f"  {'part.select':<34} {'triangles':>9} {'vertices':>8} {'islands':>7}  tiles")
        for p in r["parts"]:
            print(f"  {p['select']:<34} {p['triangles']:>9,} {p['vertices']:>8,} "
                  f"{p['uv_islands']:>7}  {tiles(p['udim_tiles'])}")
    else:
        print("  no named parts (no materials, groups, objects, meshes or nodes)")
    mt = {k: v for k, v in r["morph_targets"].items() if v}
    if mt:
        for k, v in mt.items():
            print(f"  morph targets of mesh '{k}': {', '.join(v)}")
    else:
        print("  morph targets: none")
    print(f"  skins: {r['skins']}")
    for w in r["warnings"]:
        print(f"  warning: {w}")
    return 0
