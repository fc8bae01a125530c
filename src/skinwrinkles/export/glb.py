"""Binary glTF pieces shared by the exporters: tangents, seam copies, PNG bytes, the buffer.

:class:`GlbBuffers` packs arrays into one binary buffer with its buffer views
and accessors (4-byte aligned, min/max where the spec asks for them);
:func:`vertex_tangents` gives glTF's ``TANGENT``; :func:`unweld_seam` duplicates
the seam vertices of a cylindrical texture space; :func:`png_bytes` encodes an
image for a GLB; :func:`carried_material` gives what ``part.select`` left out (the
back of the head, eyes, teeth) the colours the renderer draws it with.
"""

from __future__ import annotations

import numpy as np

from skinwrinkles.mesh.geometry import split_seam
from skinwrinkles.texture.uv import uv_and_wrap

__all__ = ["GlbBuffers", "unweld_seam", "vertex_tangents", "png_bytes", "save_mesh_glb",
           "carried_material", "carried_face_names", "srgb_to_linear", "mean_rgb"]


class GlbBuffers:
    """One GLB binary buffer with its buffer views and accessors, built as arrays are added.

    Examples
    --------
    >>> b = GlbBuffers()
    >>> b.accessor(np.zeros((3, 3)), "VEC3", bounds=True), len(b.blob())
    (0, 36)
    """

    FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125
    _DTYPES = {5126: "<f4", 5125: "<u4", 5123: "<u2"}

    def __init__(self) -> None:
        import pygltflib as gl
        self._gl = gl
        self._blob = bytearray()
        self.views: list = []
        self.accessors: list = []

    def view(self, data: bytes, target: int | None = None) -> int:
        """Append bytes as a new buffer view (4-byte aligned).

        Parameters
        ----------
        data : bytes
            The view's bytes.
        target : int, optional
            ``ARRAY_BUFFER`` (34962) or ``ELEMENT_ARRAY_BUFFER`` (34963) for vertex
            and index data.

        Returns
        -------
        int
            The buffer view's index.
        """
        while len(self._blob) % 4:
            self._blob.append(0)
        self.views.append(self._gl.BufferView(buffer=0, byteOffset=len(self._blob),
                                              byteLength=len(data), target=target))
        self._blob.extend(data)
        return len(self.views) - 1

    def accessor(self, a: np.ndarray, kind: str, target: int | None = None,
                 bounds: bool = False, comp: int | None = None) -> int:
        """Append an array as a buffer view and an accessor over it.

        Parameters
        ----------
        a : ndarray
            (count,) or (count, width) values.
        kind : str
            glTF accessor type: ``"SCALAR"``, ``"VEC2"``, ``"VEC3"``, ``"VEC4"``, ``"MAT4"``.
        target : int, optional
            As for :meth:`view`.
        bounds : bool
            Write ``min`` and ``max`` (POSITION, animation inputs and morph targets need them).
        comp : int, optional
            Component type; default FLOAT, or UNSIGNED_INT for a uint32 array.

        Returns
        -------
        int
            The accessor's index.
        """
        if comp is None:
            comp = self.UNSIGNED_INT if np.asarray(a).dtype == np.uint32 else self.FLOAT
        a = np.ascontiguousarray(np.asarray(a).astype(self._DTYPES[comp]))
        acc = self._gl.Accessor(bufferView=self.view(a.tobytes(), target), componentType=comp,
                                count=len(a), type=kind)
        if bounds:
            flat = a.reshape(len(a), -1)
            acc.min = flat.min(0).tolist()
            acc.max = flat.max(0).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def vertex_attributes(self, V: np.ndarray, N: np.ndarray, T: np.ndarray,
                          UV: np.ndarray) -> tuple[int, int, int, int]:
        """Accessors of a mesh's POSITION, NORMAL, TANGENT and TEXCOORD_0.

        Parameters
        ----------
        V : (n, 3) ndarray
            Positions, in the file's unit (with the min/max glTF asks for).
        N : (n, 3) ndarray
            Unit normals.
        T : (n, 4) ndarray
            Tangents with their handedness.
        UV : (n, 2) ndarray
            Texture coordinates, v up (written as glTF's v down).

        Returns
        -------
        tuple of int
            The four accessors' indices.
        """
        import pygltflib as gl
        return (self.accessor(V, gl.VEC3, gl.ARRAY_BUFFER, bounds=True),
                self.accessor(N, gl.VEC3, gl.ARRAY_BUFFER),
                self.accessor(T, gl.VEC4, gl.ARRAY_BUFFER),
                self.accessor(np.c_[UV[:, 0], 1.0 - UV[:, 1]], gl.VEC2, gl.ARRAY_BUFFER))

    def blob(self) -> bytes:
        """The buffer's bytes, padded to a multiple of 4.

        Returns
        -------
        bytes
            What ``GLTF2.set_binary_blob`` takes.
        """
        while len(self._blob) % 4:
            self._blob.append(0)
        return bytes(self._blob)


def unweld_seam(V: np.ndarray, F: np.ndarray, UV: np.ndarray, wrap_u: bool | None = None,
                extra: list | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """Duplicate the vertices of triangles that straddle a cylindrical seam.

    With ``wrap_u`` a triangle across the seam has corners near u = 0 and
    u = 1; each such corner gets a copy of its vertex with u + 1, so the
    triangle's texture coordinates are continuous (an importer's REPEAT
    wrapping shows the right texels). Without ``wrap_u`` nothing changes.

    Parameters
    ----------
    V : (n, 3) ndarray
        Vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray
        Texture coordinates, texture space.
    wrap_u : bool
        Texture u is periodic.
    extra : list of (n, ...) ndarray, optional
        More per-vertex arrays (normals, ...) to carry to the copies.

    Returns
    -------
    V2, F2, UV2, extra2
        The mesh with its seam copies: (n2, 3), (m, 3), (n2, 2), and each of
        ``extra`` with n2 rows.
    """
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    extra = [] if extra is None else list(extra)
    if not wrap_u:
        return V, F, UV, extra
    F2, UV2, vmap = split_seam(F, UV, True)
    if len(vmap) == len(UV):
        return V, F, UV, extra
    return np.asarray(V)[vmap], F2, UV2, [np.asarray(a)[vmap] for a in extra]


def _pil(img: np.ndarray):
    from PIL import Image

    from skinwrinkles.io.output import to_uint8
    return Image.fromarray(to_uint8(img), mode="RGB" if img.ndim == 3 else "L")


def vertex_tangents(V: np.ndarray, F: np.ndarray, UV: np.ndarray, N: np.ndarray) -> np.ndarray:
    """glTF ``TANGENT`` per vertex: xyz along +u, w the handedness, from the texture coordinates.

    MikkTSpace-style: each triangle's tangent dP/du and bitangent dP/dv (from its
    corners' positions and UVs) are accumulated at its corners weighted by the corner
    angle; at each vertex the tangent is made orthogonal to the normal and unit, and
    ``w = +1`` when ``cross(N, T)`` points along +v (our v, up in the image), else -1,
    so that a glTF viewer's bitangent ``cross(N, T) * w`` is the +y of the normal map
    (a mirrored UV island gets w = -1). A vertex whose triangles have no UV area gets
    any unit tangent orthogonal to its normal.

    Parameters
    ----------
    V : (n, 3) ndarray
        Vertex positions (any unit).
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray
        Texture coordinates per vertex, v up (split at UV seams: one UV per vertex).
    N : (n, 3) ndarray
        Unit vertex normals.

    Returns
    -------
    (n, 4) float64 ndarray
        Unit xyz tangents orthogonal to N and w in {-1, +1}.

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]); F = np.array([[0, 1, 2]])
    >>> vertex_tangents(V, F, V[:, :2], np.tile([0., 0, 1], (3, 1)))[0].tolist()
    [1.0, 0.0, 0.0, 1.0]
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    UV = np.asarray(UV, np.float64)
    N = np.asarray(N, np.float64)
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    t0, t1, t2 = UV[F[:, 0]], UV[F[:, 1]], UV[F[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    d1, d2 = t1 - t0, t2 - t0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-20
    r = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    tan = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r        # dP/du
    bit = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r        # dP/dv
    # unit per triangle, so a corner's weight is its angle only (as MikkTSpace)
    tan /= np.maximum(np.linalg.norm(tan, axis=1), 1e-300)[:, None]
    bit /= np.maximum(np.linalg.norm(bit, axis=1), 1e-300)[:, None]
    T = np.zeros_like(V)
    B = np.zeros_like(V)
    P = (p0, p1, p2)
    for k in range(3):
        a = P[(k + 1) % 3] - P[k]
        b = P[(k + 2) % 3] - P[k]
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        w = np.arccos(np.clip(cos, -1.0, 1.0))[:, None]
        np.add.at(T, F[:, k], tan * w)
        np.add.at(B, F[:, k], bit * w)
    T -= N * np.einsum("ij,ij->i", T, N)[:, None]          # Gram-Schmidt against the normal
    length = np.linalg.norm(T, axis=1)
    bad = ~(length > 1e-12)
    if bad.any():                                           # no UV area here: any tangent
        axis = np.where(np.abs(N[bad, 0:1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        T[bad] = axis - N[bad] * np.einsum("ij,ij->i", axis, N[bad])[:, None]
        length[bad] = np.linalg.norm(T[bad], axis=1)
    T /= np.maximum(length, 1e-300)[:, None]
    w = np.where(np.einsum("ij,ij->i", np.cross(N, T), B) < 0.0, -1.0, 1.0)
    return np.concatenate([T, w[:, None]], axis=1)


def png_bytes(img: np.ndarray) -> bytes:
    """An 8-bit PNG of an image in [0, 1] (RGB or grey), as bytes (for a GLB's images).

    Parameters
    ----------
    img : (h, w) or (h, w, 3) float ndarray
        Values in [0, 1].

    Returns
    -------
    bytes
        The PNG file.
    """
    import io
    buf = io.BytesIO()
    _pil(img).save(buf, format="PNG")
    return buf.getvalue()


def srgb_to_linear(c) -> np.ndarray:
    """The sRGB transfer function undone (IEC 61966-2-1): code values to linear light.

    Parameters
    ----------
    c : array_like
        sRGB values in [0, 1].

    Returns
    -------
    ndarray of float64
        Linear values in [0, 1], the same shape.

    Examples
    --------
    >>> srgb_to_linear([0.0, 0.5, 1.0]).round(3).tolist()
    [0.0, 0.214, 1.0]
    """
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def mean_rgb(img) -> np.ndarray:
    """The mean colour of an RGB image, from at most 64 x 64 of its texels (a base-colour
    map of 16K texels a side is averaged in microseconds).

    Parameters
    ----------
    img : (h, w, 3) array_like
        The image (a flat one gives its colour exactly).

    Returns
    -------
    (3,) float64 ndarray

    Examples
    --------
    >>> mean_rgb(np.full((4096, 4096, 3), 0.25)).tolist()
    [0.25, 0.25, 0.25]
    """
    a = np.asarray(img)
    a = a.reshape(1, 1, 3) if a.ndim == 1 else a
    h, w = a.shape[:2]
    return a[::max(1, h // 64), ::max(1, w // 64)].reshape(-1, 3).astype(np.float64).mean(axis=0)


def carried_material(name: str, skin_rgb) -> tuple[list[float], str]:
    """The base colour factor and alpha mode of a carried (unwrinkled) part's material.

    By the part's kind (:func:`skinwrinkles.render.skin_color.material_kind` of its
    material name): skin (the back of the head, the neck, a material with no telling
    name) gets the colour of Equation 6 without wrinkles, the very colour the wrinkled
    material's ``baseColorTexture`` holds, so no edge shows at the border between them;
    sclera, iris, teeth, gums and lashes the renderer's reflectances
    (:data:`~skinwrinkles.render.skin_color.MATERIAL_ALBEDO`); the see-through layers
    of a production head (eye occlusion, tear film, eye blend shells, lash and brow
    cards) alpha 0 in ``MASK`` mode, so they hide nothing. Each colour is taken as an
    8-bit sRGB value, as an importer reads the wrinkled material's PNG (glTF's factor is
    linear), so a carried part matches the skin and the renderer's picture.

    Parameters
    ----------
    name : str
        The material's name (with or without ``material:``).
    skin_rgb : (3,) array_like
        Equation 6's colour (``SkinColor.rgb()``), in [0, 1].

    Returns
    -------
    factor : list of 4 float
        glTF ``baseColorFactor`` (linear RGBA).
    alpha_mode : {'OPAQUE', 'MASK'}
        glTF ``alphaMode``.

    Examples
    --------
    >>> carried_material("M_EyeOcclusion", [0.9, 0.7, 0.6])
    ([1.0, 1.0, 1.0, 0.0], 'MASK')
    >>> carried_material("M_BackHead", [1.0, 1.0, 1.0])
    ([1.0, 1.0, 1.0, 1.0], 'OPAQUE')
    """
    from skinwrinkles.io.output import to_uint8
    from skinwrinkles.render.skin_color import MATERIAL_ALBEDO, material_kind
    k = material_kind(name)
    if k < 0:
        return [1.0, 1.0, 1.0, 0.0], "MASK"
    rgb = skin_rgb if MATERIAL_ALBEDO[k] is None else MATERIAL_ALBEDO[k]
    lin = srgb_to_linear(to_uint8(np.asarray(rgb, dtype=np.float64).reshape(3)) / 255.0)
    return [round(float(x), 6) for x in lin] + [1.0], "OPAQUE"


def carried_face_names(carried, names: list) -> list:
    """The carried triangles' material names, the front of each sclera as its eye's iris.

    A production eyeball's iris is a texture, or a mesh behind a sclera that is drawn
    see-through: the renderer paints an iris on the front of each sclera instead
    (:func:`skinwrinkles.session.rendering.carried_kinds`), and so do the exports, by
    giving those triangles the eye's iris material (``M_ScleraLeft`` -> ``M_IrisLeft``,
    the file's own iris material when it has one).

    Parameters
    ----------
    carried : namespace
        :attr:`Session.carried_mesh`.
    names : list of str
        Each carried triangle's material name, in ``carried.F``'s order.

    Returns
    -------
    list of str
        The names, the painted irises' changed.
    """
    import re

    from skinwrinkles.render.skin_color import MATERIAL_KINDS, material_kind
    from skinwrinkles.session.rendering import carried_kinds
    names = list(names)
    if len(names) != len(carried.F):
        return names
    iris, sclera = MATERIAL_KINDS.index("iris"), MATERIAL_KINDS.index("sclera")
    renamed: dict[str, str] = {}
    for q in np.flatnonzero(carried_kinds(carried) == iris):
        n = names[q]
        if material_kind(n) != sclera:
            continue
        if n not in renamed:
            to = re.sub("(?i)sclera", "Iris", n)
            renamed[n] = to if material_kind(to) == iris else f"Iris ({len(renamed)})"
        names[q] = renamed[n]
    return names


def save_mesh_glb(path, name: str, primitives: list, buf: "GlbBuffers", materials: list,
                  textures: list, images: list, samplers: list):
    """Write one mesh of ``primitives`` under one node as a GLB, atomically.

    Parameters
    ----------
    path : str or Path
        The ``.glb`` to write (through a temporary name, renamed when complete).
    name : str
        The node's and the mesh's name.
    primitives : list of pygltflib.Primitive
        Their accessors are ``buf``'s.
    buf : GlbBuffers
        The binary chunk, its buffer views and accessors.
    materials, textures, images, samplers : lists of pygltflib objects
        As the primitives and materials refer to them.

    Returns
    -------
    Path
        ``path``.
    """
    from pathlib import Path

    import pygltflib as gl

    from skinwrinkles.io.output import atomic_path
    blob = buf.blob()
    g = gl.GLTF2(asset=gl.Asset(version="2.0", generator="skinwrinkles"),
                 scene=0, scenes=[gl.Scene(nodes=[0])], nodes=[gl.Node(mesh=0, name=name)],
                 meshes=[gl.Mesh(name=name, primitives=primitives)], accessors=buf.accessors,
                 bufferViews=buf.views, buffers=[gl.Buffer(byteLength=len(blob))],
                 materials=materials, textures=textures, images=images, samplers=samplers)
    g.set_binary_blob(blob)
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(b"".join(g.save_to_bytes()))
    return path
