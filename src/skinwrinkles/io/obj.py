"""Reading Wavefront OBJ as the file says it: per-corner UVs, materials, groups.

Every face keeps its corners' texture coordinates (``f v/vt``), through quads
and n-gons (convex faces split as fans, concave ones by ear clipping), so UV
seams survive; ``usemtl``, ``g`` and ``o`` become the mesh's named face sets
(``material:NAME``, ``group:NAME``, ``object:NAME``). The file's ``v`` lines are
already the welded surface (faces share them; seams split only ``vt``), so they
are kept one to one and in order (positions that merely coincide, such as an
eye's rim on the eyelid, stay apart). The text may be UTF-8 (with or without a byte-order
mark) or, failing that, latin-1. Plain ``.obj`` or gzip-compressed ``.obj.gz``.
"""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np

from skinwrinkles.core.errors import MeshError
from skinwrinkles.mesh.polygons import per_vertex_uv, triangulate_faces

__all__ = ["read_obj", "decode_text", "check_obj_stream", "MAX_LINE", "CHUNK"]

MAX_LINE = 1 << 20
"""The longest line of a text OBJ read (a longer one is refused)."""

_FIX = "repair or re-export the file"

CHUNK = 1 << 22
"""Bytes read at a time by :func:`check_obj_stream`."""


def check_obj_stream(path: str | Path) -> None:
    """Refuse a file that is not OBJ text before its size is trusted: NUL bytes, a huge line.

    Reads :data:`CHUNK` bytes at a time and stops at the first problem, so a
    12 GiB file of zeros behind a few lines of text is refused after a few MiB.

    Parameters
    ----------
    path : path-like
        The ``.obj`` (or ``.obj.gz``).

    Raises
    ------
    MeshError
        NUL bytes (a binary file) or a line longer than :data:`MAX_LINE`, naming the line.
    """
    path = Path(path)
    src = str(path)
    opener = gzip.open if path.name.lower().endswith(".gz") else open
    lineno, run = 1, 0
    try:
        with opener(path, "rb") as fh:
            while True:
                chunk = fh.read(CHUNK)
                if not chunk:
                    return
                z = chunk.find(b"\x00")
                if z >= 0:
                    at = lineno + chunk.count(b"\n", 0, z)
                    raise MeshError("this is a binary file, not a text OBJ", file=src,
                                    place=f"line {at}",
                                    fix="export the mesh as Wavefront OBJ (text)")
                last = chunk.rfind(b"\n")
                longest = run + (chunk.find(b"\n") if last >= 0 else len(chunk))
                if last >= 0:
                    longest = max(longest, max(map(len, chunk[:last].split(b"\n"))))
                    run = len(chunk) - last - 1
                else:
                    run = longest
                if max(longest, run) > MAX_LINE:
                    at = lineno + (chunk.count(b"\n") if run > MAX_LINE else 0)
                    raise MeshError(f"a line longer than {MAX_LINE // 2**20} MiB", file=src,
                                    place=f"line {at}",
                                    fix="this is not a text OBJ: export the mesh as Wavefront OBJ again")
                lineno += chunk.count(b"\n")
    except (OSError, EOFError) as e:
        raise MeshError(f"cannot be read ({type(e).__name__}: {e})", file=src,
                        fix="export the mesh as Wavefront OBJ again") from None


def decode_text(raw: bytes) -> str:
    """A text file's bytes as text: UTF-8 (a byte-order mark dropped), else latin-1.

    Parameters
    ----------
    raw : bytes
        The file's bytes.

    Returns
    -------
    str

    Examples
    --------
    >>> decode_text(b"\\xef\\xbb\\xbfv 1 2 3"), decode_text(b"# caf\\xe9")
    ('v 1 2 3', '# café')
    """
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _read_bytes(path: Path) -> bytes:
    src = str(path)
    try:
        if path.name.lower().endswith(".gz"):
            with gzip.open(path, "rb") as fh:
                return fh.read()
        return path.read_bytes()
    except (OSError, EOFError) as e:
        raise MeshError(f"cannot be read ({type(e).__name__}: {e})", file=src,
                        fix="export the mesh as Wavefront OBJ again") from None


def _floats(rows: list, lines: list, n: int, what: str, src: str) -> np.ndarray:
    """``rows`` of number strings as an (len, n) array; the first bad line named."""
    if not rows:
        return np.zeros((0, n))
    try:
        return np.array(rows, dtype=np.float64)
    except ValueError:
        for r, ln in zip(rows, lines):
            try:
                [float(x) for x in r]
            except ValueError:
                raise MeshError(f"{what} line '{' '.join(r)[:40]}' is not numeric", file=src,
                                place=f"line {ln}", fix=_FIX) from None
        raise


def _fast_corners(rows: list, k: int, counts: np.ndarray):
    """The corners of faces of ``k`` corners parsed in one vectorised pass, or None.

    Only when every corner has the same ``v``, ``v/t``, ``v//n`` or ``v/t/n`` form and
    every index is in range; anything else (and every error) goes the slow, line-naming
    way.
    """
    if not rows:
        return None
    first = rows[0][1][0]
    form = tuple(bool(x) for x in first.split("/"))
    if not form[0] or len(form) > 3:
        return None
    nsl = len(form) - 1
    toks = [t for _, tt, _ in rows for t in tt]
    flat = " ".join(toks)
    if flat.count("/") != nsl * len(toks):
        return None
    if len(form) == 3 and not form[1]:
        if flat.count("//") != len(toks):
            return None
        flat = flat.replace("//", "/")
        form = (True, False, True)
    elif not all(form) and flat.count("//"):
        return None
    width = sum(form)
    try:
        a = np.array(flat.replace("/", " ").split(), dtype=np.int64)
    except ValueError:
        return None
    if len(a) != width * len(toks):
        return None
    a = a.reshape(len(rows), k, width)
    ids = np.array([fid for _, _, fid in rows], dtype=np.int64)
    cv, ct, cn = counts[ids, 0][:, None], counts[ids, 1][:, None], counts[ids, 2][:, None]

    def fix(x, c):
        if (x == 0).any() or (x > c).any() or (x < -c).any():
            return None
        return np.where(x > 0, x - 1, c + x)

    vi = fix(a[..., 0], cv)
    if vi is None:
        return None
    col = 1
    ti = np.zeros_like(vi)
    has_t = len(form) > 1 and form[1]
    if has_t:
        ti = fix(a[..., col], ct)
        if ti is None:
            return None
        col += 1
    if len(form) == 3 and form[2] and fix(a[..., col], cn) is None:
        return None
    return vi, ti, ids, bool(has_t), bool(has_t)


def read_obj(path: str | Path, factor: float = 1.0) -> dict:
    """Read an OBJ's triangles, per-corner UVs and named face sets.

    Parameters
    ----------
    path : path-like
        The ``.obj`` (or ``.obj.gz``).
    factor : float
        Millimetres per file unit; positions are multiplied by it.

    Returns
    -------
    dict
        ``V`` (n, 3) the file's positions in mm, ``F`` (m, 3), ``UV`` ((n, 2) per
        vertex, (k, 2) with ``FUV`` (m, 3) when there are UV seams, or None),
        ``FUV``, ``groups`` (name -> triangle indices), ``warnings``.

    Raises
    ------
    MeshError
        A binary file, a line past :data:`MAX_LINE`, a number that is not one, a
        face of fewer than 3 corners, or a ``v``, ``vt`` or ``vn`` index out of
        range: one line naming the file and line.
    """
    path = Path(path)
    src = str(path)
    raw = _read_bytes(path)
    if b"\x00" in raw:
        ln = raw[:raw.index(b"\x00")].count(b"\n") + 1
        raise MeshError("this is a binary file, not a text OBJ", file=src, place=f"line {ln}",
                        fix="export the mesh as Wavefront OBJ (text)")
    text = decode_text(raw)
    del raw
    v_rows, v_lines, vt_rows, vt_lines = [], [], [], []
    nvn = 0
    faces: dict[int, list] = {}          # corner count -> list of (line, tokens, order)
    face_state: list[tuple[int, int, int]] = []   # per face: (material, group-set, object) ids
    mats: dict[str, int] = {}
    grps: dict[tuple, int] = {}
    objs: dict[str, int] = {}
    cur = [-1, -1, -1]
    counts_at = []                       # per face: (nv, nvt, nvn) so far, for relative indices
    nface = 0
    for lineno, line in enumerate(text.split("\n"), 1):
        if len(line) > MAX_LINE:
            raise MeshError(f"a line longer than {MAX_LINE // 2**20} MiB", file=src,
                            place=f"line {lineno}", fix="this is not a text OBJ: export the "
                            "mesh as Wavefront OBJ again")
        parts = line.split()
        if not parts:
            continue
        tag = parts[0]
        if tag == "v":
            if len(parts) < 4:
                raise MeshError("a vertex needs three coordinates", file=src,
                                place=f"line {lineno}", fix=_FIX)
            v_rows.append(parts[1:4])
            v_lines.append(lineno)
        elif tag == "vt":
            r = (parts[1:3] + ["0"])[:2] if len(parts) > 1 else ["x", "x"]
            vt_rows.append(r)
            vt_lines.append(lineno)
        elif tag == "vn":
            nvn += 1
        elif tag == "f":
            k = len(parts) - 1
            if k < 3:
                raise MeshError(f"a face with {k} corner(s)", file=src, place=f"line {lineno}",
                                fix="faces need at least 3 corners; remove points and lines")
            faces.setdefault(k, []).append((lineno, parts[1:], nface))
            face_state.append(tuple(cur))
            counts_at.append((len(v_rows), len(vt_rows), nvn))
            nface += 1
        elif tag == "usemtl":
            name = " ".join(parts[1:]) or "(unnamed)"
            cur[0] = mats.setdefault(name, len(mats))
        elif tag == "g":
            key = tuple(parts[1:]) or ("default",)
            cur[1] = grps.setdefault(key, len(grps))
        elif tag == "o":
            name = " ".join(parts[1:]) or "(unnamed)"
            cur[2] = objs.setdefault(name, len(objs))
    del text
    V = _floats(v_rows, v_lines, 3, "vertex", src) * factor
    UVall = _floats(vt_rows, vt_lines, 2, "texture coordinate", src)
    nv, nvt = len(V), len(UVall)
    # corners, grouped by corner count; faces renumbered in that grouped order
    groups_v, groups_t, face_ids = [], [], []
    has_t_all, has_t_any = True, False
    counts = np.array(counts_at, dtype=np.int64).reshape(-1, 3)
    for k in sorted(faces):
        rows = faces[k]
        fast = _fast_corners(rows, k, counts)
        if fast is not None:
            vi, ti, ids, t_all, t_any = fast
            has_t_all &= t_all
            has_t_any |= t_any
            groups_v.append(vi)
            groups_t.append(ti)
            face_ids.append(ids)
            continue
        vi = np.zeros((len(rows), k), np.int64)
        ti = np.full((len(rows), k), 0, np.int64)
        ids = np.zeros(len(rows), np.int64)
        for r, (ln, toks, fid) in enumerate(rows):
            cv, ct, _ = counts_at[fid]
            ids[r] = fid
            for c, tok in enumerate(toks):
                sub = tok.split("/")
                try:
                    a = int(sub[0])
                except ValueError:
                    raise MeshError(f"face index '{tok}' is not an integer", file=src,
                                    place=f"line {ln}", fix=_FIX) from None
                if a == 0 or a > cv or a < -cv:
                    raise MeshError(f"face index {a} is out of range (vertices so far: {cv})",
                                    file=src, place=f"line {ln}",
                                    fix="re-export the mesh; its face indices are out of range")
                vi[r, c] = a - 1 if a > 0 else cv + a
                t = sub[1] if len(sub) > 1 else ""
                if t:
                    try:
                        b = int(t)
                    except ValueError:
                        raise MeshError(f"texture coordinate index '{tok}' is not an integer",
                                        file=src, place=f"line {ln}", fix=_FIX) from None
                    if b == 0 or b > ct or b < -ct:
                        raise MeshError(f"texture coordinate index {b} is out of range "
                                        f"(texture coordinates so far: {ct})", file=src,
                                        place=f"line {ln}", fix="re-export the mesh with its "
                                        "UVs, or remove the '/vt' parts of the faces")
                    ti[r, c] = b - 1 if b > 0 else ct + b
                    has_t_any = True
                else:
                    has_t_all = False
                if len(sub) > 2 and sub[2]:
                    try:
                        n_ = int(sub[2])
                    except ValueError:
                        raise MeshError(f"normal index '{tok}' is not an integer", file=src,
                                        place=f"line {ln}", fix=_FIX) from None
                    cn = counts_at[fid][2]
                    if n_ == 0 or n_ > cn or n_ < -cn:
                        raise MeshError(f"normal index {n_} is out of range (normals so far: "
                                        f"{cn})", file=src, place=f"line {ln}",
                                        fix="re-export the mesh with its normals, or remove the "
                                            "'//vn' parts of the faces")
        groups_v.append(vi)
        groups_t.append(ti)
        face_ids.append(ids)
    warnings: list[str] = []
    corners, face_of = triangulate_faces(V, groups_v)
    flat_v = np.concatenate([g.ravel() for g in groups_v]) if groups_v else np.zeros(0, np.int64)
    flat_t = np.concatenate([g.ravel() for g in groups_t]) if groups_t else np.zeros(0, np.int64)
    fid_of = np.concatenate(face_ids)[face_of] if face_ids else np.zeros(0, np.int64)
    order = np.argsort(fid_of, kind="stable")            # triangles in the file's face order
    corners, fid_of = corners[order], fid_of[order]
    F = flat_v[corners]
    FUV = flat_t[corners] if (nvt and has_t_all) else None
    if has_t_any and not has_t_all:
        warnings.append(f"{src}: some faces have texture coordinates and some do not; "
                            "the UVs are dropped (give every face its '/vt')")
    UV = None
    if FUV is not None:
        pv = per_vertex_uv(F, UVall, FUV, len(V))
        if pv is not None:
            UV, FUV = pv, None
        else:
            UV = UVall
    state = np.array(face_state, dtype=np.int64).reshape(-1, 3)[fid_of]
    groups: dict[str, np.ndarray] = {}
    for prefix, table, col in (("material", mats, 0), ("object", objs, 2)):
        for name, i in table.items():
            sel = np.flatnonzero(state[:, col] == i)
            if len(sel):
                groups[f"{prefix}:{name}"] = sel
    for names, i in grps.items():
        sel = np.flatnonzero(state[:, 1] == i)
        for name in names:
            if len(sel):
                key = f"group:{name}"
                groups[key] = np.union1d(groups[key], sel) if key in groups else sel
    return {"V": V, "F": F, "UV": UV, "FUV": FUV, "groups": groups, "warnings": warnings,
            "n_file_vertices": nv}
