"""Export a wrinkled scene for other tools: glTF 2.0 or OBJ + MTL, with its maps.

What is written (``skinwrinkles export SCENE --out DIR``):

* the mesh with its large-scale wrinkles displaced (refined around them when the
  scene says so), as ``wrinkled.glb`` (glTF 2.0 binary, metres, as glTF
  requires) or ``wrinkled.obj`` + ``wrinkled.mtl``; for an animated scene one
  file per frame (``frame_0000.glb``, ...), each frame with its wrinkles
  modulated by the skin's shrinkage (Equations 4 and 5);
* ``base_color.png``: the skin colour of Equation 6, ``c = b - m a_m - h a_h``
  (glTF ``baseColorTexture``; OBJ ``map_Kd``);
* ``normal.png``: the tangent-space normal map of the fine-scale wrinkles
  (glTF ``normalTexture``, OpenGL / glTF convention, +x = +u, +y = +v, so no
  green flip is needed in Blender or Unity; Unreal expects DirectX and flips
  green on import when told the map is OpenGL);
* ``height.png``, ``height_1.png``, ``height_2.png``: 16-bit height maps
  (1 = untouched skin) of the superimposed and the two fine-scale families
  (OBJ ``map_Bump``); ``normal16.png`` the normal map at 16 bits;
* for an animation with fine-scale wrinkles, each frame's own height and
  normal map, the fine wrinkles modulated by that frame's shrinkage
  (Equations 4 and 5): embedded in ``frame_0000.glb`` (and written as
  ``frame_0000_height.png``), or ``frame_0000.mtl`` naming
  ``frame_0000_normal.png`` for OBJ; the top-level maps are the carved,
  unmodulated ones;
* ``export.json``: what was written, counts, units and conventions.

Textures embedded in the ``.glb`` are 8-bit PNGs (what every glTF importer
reads); the 16-bit files lie beside it. glTF texture coordinates have v
downward, trimesh flips them on export, so an image written with row 0 at
v = 1 (this project's convention) maps the right way up.

Cylindrical texture spaces (u wraps around) get their seam vertices
duplicated so that no triangle interpolates u across the whole texture: the
exported vertex count is then larger than the mesh's (``export.json`` says
by how many).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from skinwrinkles.core.resources import (export_bytes, frame_bytes, require_frames,
                                          require_memory)
from skinwrinkles.core.units import EXPORT_UNITS, UNIT_TO_MM
from skinwrinkles.io.meshes import write_obj as write_obj_file
from skinwrinkles.io.output import atomic_path
from skinwrinkles.mesh.geometry import split_seam, vertex_normals
from skinwrinkles.texture.uv import uv_and_wrap
from skinwrinkles.session import Session

__all__ = ["Maps", "bake_maps", "unweld_seam", "write_gltf", "write_obj", "export_scene",
           "FORMATS", "UNIT_SCALE"]

FORMATS = ("gltf", "obj")
UNIT_SCALE = {u: 1.0 / UNIT_TO_MM[u] for u in EXPORT_UNITS}
"""Factor from millimetres to each unit an export may be written in (from the one table,
:data:`skinwrinkles.core.units.UNIT_TO_MM`)."""


@dataclass
class Maps:
    """The texture images of an export, each row 0 at v = 1, values in [0, 1].

    Attributes
    ----------
    heights : list of (size, size) ndarray
        The two families' height images (1 = untouched skin).
    height : (size, size) ndarray
        Their superimposition.
    normal : (size, size, 3) ndarray
        Tangent-space normal map.
    base_color : (size, size, 3) ndarray
        Equation 6 colour.
    depth_px : float
        The bump depth used for the normal map, in texels.
    """

    heights: list
    height: np.ndarray
    normal: np.ndarray
    base_color: np.ndarray
    depth_px: float


def bake_maps(heights: list, combine: str, bump_depth_mm: float, texel_mm: float,
              base_rgb: np.ndarray, wrap_u: bool = False, color_size: int | None = None) -> Maps:
    """The export's images from the fine-scale height fields and the skin colour.

    Parameters
    ----------
    heights : list of (size, size) ndarray
        The fine-scale height images (1 = untouched skin).
    combine : {'sum', 'min'}
        How the families are superimposed (``fine.combine``).
    bump_depth_mm : float
        How deep a furrow of height 0 is, mm (``fine.bump_depth_mm``).
    texel_mm : float
        The side of a texel on the skin, mm.
    base_rgb : (3,) ndarray
        The colour of Equation 6 (``SkinColor.rgb()``), in [0, 1].
    wrap_u : bool
        Texture u is periodic.
    color_size : int, optional
        Side of the base-colour image in pixels (default: the height images' size).

    Returns
    -------
    Maps
        The height, normal and base-colour images.
    """
    from skinwrinkles.wrinkles.furrows import normal_map, superimpose
    h = np.asarray(heights[0], dtype=np.float64)
    for other in heights[1:]:
        h = superimpose(h, other, combine)
    depth_px = float(bump_depth_mm / texel_mm) if texel_mm > 0 and np.isfinite(texel_mm) else 1.0
    nrm = normal_map(h, depth_px=depth_px, wrap_u=wrap_u)
    size = h.shape[0] if color_size is None else int(color_size)
    base = np.broadcast_to(np.clip(np.asarray(base_rgb, float), 0, 1), (size, size, 3)).copy()
    return Maps(heights=[np.asarray(x, float) for x in heights], height=h, normal=nrm,
                base_color=base, depth_px=depth_px)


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


def write_gltf(path: str | Path, V: np.ndarray, F: np.ndarray, UV: np.ndarray, N: np.ndarray,
               maps: Maps, unit: str = "m", name: str = "skin") -> Path:
    """Write a binary glTF 2.0 (.glb) with a PBR skin material, textures embedded.

    Parameters
    ----------
    path : path-like
        The ``.glb`` to write (atomically).
    V : (n, 3) ndarray, mm
        Vertices; written in ``unit`` (glTF's own unit is the metre).
    F : (m, 3) ndarray
        Triangles.
    UV : (n, 2) ndarray
        Texture coordinates, v up.
    N : (n, 3) ndarray
        Unit vertex normals.
    maps : Maps
        ``base_color`` becomes ``baseColorTexture``, ``normal`` ``normalTexture``.
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates.
    name : str
        Name of the mesh and material in the file.

    Returns
    -------
    Path
        The file written.
    """
    import trimesh
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    mat = PBRMaterial(name=name, baseColorTexture=_pil(maps.base_color),
                      normalTexture=_pil(maps.normal), metallicFactor=0.0,
                      roughnessFactor=0.6, doubleSided=False)
    mesh = trimesh.Trimesh(vertices=np.asarray(V, float) / UNIT_TO_MM[unit],
                           faces=np.asarray(F, np.int64), vertex_normals=np.asarray(N, float),
                           visual=TextureVisuals(uv=np.asarray(UV, float), material=mat),
                           process=False, validate=False)
    data = trimesh.exchange.gltf.export_glb(trimesh.Scene(geometry={name: mesh}),
                                            include_normals=True)
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def write_mtl(path: str | Path, name: str = "skin", normal: str = "normal.png",
              height: str = "height.png") -> Path:
    """An MTL naming ``base_color.png`` (map_Kd), the normal map (norm) and the height (map_Bump)."""
    text = (f"# skinwrinkles export\nnewmtl {name}\nKa 0 0 0\nKd 1 1 1\nKs 0.04 0.04 0.04\n"
            f"Ns 40\nillum 2\nmap_Kd base_color.png\nnorm {normal}\nmap_Bump {height}\n")
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_obj(path: str | Path, V: np.ndarray, F: np.ndarray, UV: np.ndarray, N: np.ndarray,
              mtl: str = "wrinkled.mtl", unit: str = "m", name: str = "skin") -> Path:
    """Write an OBJ with texture coordinates and normals that uses material ``name`` of ``mtl``.

    Written through the one OBJ writer, :func:`skinwrinkles.io.meshes.write_obj`.

    Parameters
    ----------
    path : path-like
        The ``.obj`` to write.
    V : (n, 3) ndarray
        Vertices, mm; written in ``unit``.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray
        Texture coordinates, v up.
    N : (n, 3) ndarray
        Unit vertex normals.
    mtl : str
        The material library file the OBJ names (``mtllib``).
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates.
    name : str
        The material (``usemtl``) and object name.

    Returns
    -------
    Path
        The file written.
    """
    if unit not in EXPORT_UNITS:
        raise ValueError(f"unit must be one of {', '.join(EXPORT_UNITS)}, got {unit!r}")
    return write_obj_file(path, V, F, UV, N, unit=unit, mtllib=mtl, material=name,
                          comment=f"skinwrinkles export, unit {unit}")


@dataclass
class ExportReport:
    """What :func:`export_scene` wrote."""

    files: list = field(default_factory=list)
    info: dict = field(default_factory=dict)


def _out_folder(stage: Path) -> Path:
    """The output folder an OutputDir's staging folder will be committed to (for messages)."""
    return stage.parent if stage.name.startswith(".staging-") else stage


def export_scene(scene, path: Callable[[str], Path], fmt: str = "gltf", frames: int | None = None,
                 size: int | None = None, unit: str = "m", animate_maps: bool = True,
                 progress=None) -> ExportReport:
    """Export a scene's wrinkled mesh and maps through ``path(name)``.

    Parameters
    ----------
    scene : Scene
        The scene to export.
    path : callable
        Gives where to write each file name (``OutputDir.path``).
    fmt : {'gltf', 'obj'}
        File format.
    frames : int, optional
        Frames of the animation to write (default: the scene's
        ``animation.frames`` when it is animated; 1 = the rest pose only).
    size : int, optional
        Texture side in pixels (default ``fine.size``).
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates (glTF importers expect metres).
    animate_maps : bool
        For an animation, give each frame its own height and normal map, the
        fine-scale wrinkles modulated by that frame's shrinkage (Equations 4
        and 5, ``fine.r_fine``); otherwise every frame uses the carved maps.
    progress : callable, optional
        Called with a one-line message as each step starts.

    Returns
    -------
    ExportReport
        The files written and their sizes.
    """
    from skinwrinkles.core.errors import UsageError
    from skinwrinkles.wrinkles.furrows import texel_size_mm
    from skinwrinkles.io.output import save_png16, save_png8
    if fmt not in FORMATS:
        raise UsageError(f"unknown export format '{fmt}'", place="--format",
                         fix=f"use one of {', '.join(FORMATS)}")
    if unit not in UNIT_SCALE:
        raise UsageError(f"unknown unit '{unit}'", place="--unit",
                         fix=f"use one of {', '.join(UNIT_SCALE)}")
    say = progress or (lambda s: None)
    side = int(size or scene.fine.size)
    require_memory(export_bytes(side, max(len(scene.field), 2)),
                   f"exporting {side} x {side} textures", place="--size",
                   fix="give a smaller --size")
    t0 = time.perf_counter()
    model = Session(scene, size=size)
    heights = model.heights()
    if not heights:  # no fine wrinkles: flat skin
        blank = np.ones((model.size, model.size))
        heights = [blank, blank.copy()]
    t_build = time.perf_counter() - t0
    F, space = model.F, model.rest_space
    texel = texel_size_mm(model.V_rest, F, space, model.size)
    fine = scene.fine
    maps = bake_maps(heights, getattr(fine, "combine", "sum"),
                     float(getattr(fine, "bump_depth_mm", 0.08)), texel, scene.skin.rgb(),
                     wrap_u=space.wrap_u)
    rep = ExportReport()

    def put(name):
        rep.files.append(name)
        return path(name)

    for k, h in enumerate(maps.heights):
        save_png16(put(f"height_{k + 1}.png"), h)
    save_png16(put("height.png"), maps.height)
    save_png16(put("normal16.png"), maps.normal)
    save_png8(put("normal.png"), maps.normal)
    save_png8(put("base_color.png"), maps.base_color)
    animated = model.animated and model.duration > 0
    n_frames = (int(frames) if frames is not None else
                (int(scene.animation.frames) if animated else 1))
    if n_frames < 1:
        raise UsageError(f"--frames {n_frames} must be at least 1", place="--frames",
                         fix="give 1 for the rest pose, or more for an animation")
    if not animated:
        n_frames = 1
    ext = "glb" if fmt == "gltf" else "obj"
    per_frame_maps = animate_maps and n_frames > 1 and bool(model.fields)
    if fmt == "obj" and not per_frame_maps:
        write_mtl(put("wrinkled.mtl"))
    require_frames(n_frames, frame_bytes(
        int(1.1 * len(model.V_rest)) + 16, len(F), ext, model.size ** 2 * per_frame_maps,
        model.size ** 2 * (per_frame_maps and fmt == "obj")), _out_folder(path(f"wrinkled.{ext}").parent))
    times = np.linspace(0.0, model.duration, n_frames) if n_frames > 1 else np.array([0.0])
    hm = model.height_modulator() if per_frame_maps else None
    r_fine = model.r_fine
    n_out = None
    for i, t in enumerate(times):
        fr = model.frame(float(t))
        V = np.asarray(fr.V, float)
        N = vertex_normals(V, F)
        V2, F2, UV2, (N2,) = unweld_seam(V, F, space, None, [N])
        n_out = len(V2)
        stem = f"frame_{i:04d}" if n_frames > 1 else "wrinkled"
        fmaps = maps
        if hm is not None:
            # the fine wrinkles of this frame: heights modulated by the shrinkage (Eq. 4, 5)
            from skinwrinkles.wrinkles.furrows import normal_map
            h = hm(np.asarray(fr.s_fine), r_fine)
            fmaps = replace(maps, height=h, normal=normal_map(h, maps.depth_px, space.wrap_u))
            save_png16(put(f"{stem}_height.png"), h)
            if fmt == "obj":
                save_png8(put(f"{stem}_normal.png"), fmaps.normal)
                write_mtl(put(f"{stem}.mtl"), normal=f"{stem}_normal.png",
                          height=f"{stem}_height.png")
        if fmt == "gltf":
            write_gltf(put(f"{stem}.glb"), V2, F2, UV2, N2, fmaps, unit=unit, name=scene.name)
        else:
            write_obj(put(f"{stem}.obj"), V2, F2, UV2, N2, unit=unit,
                      mtl=f"{stem}.mtl" if hm is not None else "wrinkled.mtl")
        say(f"{stem}.{ext}: {len(V2)} vertices at t = {t:.3f} s")
    rep.info = {
        "scene": scene.name, "format": fmt, "unit": unit, "frames": n_frames,
        "times_s": times.tolist(), "animated": bool(animated),
        "per_frame_maps": bool(per_frame_maps), "r_fine": r_fine,
        "vertices": int(len(model.V_rest)), "vertices_written": int(n_out),
        "seam_duplicates": int(n_out - len(model.V_rest)), "triangles": int(len(F)),
        "texture_size": int(model.size), "texel_mm": float(texel),
        "normal_map": {"depth_px": maps.depth_px, "bump_depth_mm":
                       float(getattr(fine, "bump_depth_mm", 0.08)),
                       "convention": "tangent space, OpenGL/glTF (+x = +u, +y = +v up, +z out)"},
        "base_color_rgb": np.asarray(scene.skin.rgb()).tolist(),
        "large_wrinkles": len(scene.large.wrinkles), "notes": list(model.notes),
        "seconds": {"build": t_build, "total": time.perf_counter() - t0},
    }
    return rep
