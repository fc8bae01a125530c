"""Offscreen rendering of a scene's animation through its runtime (Section 8).

:func:`render_scene` takes a :class:`~skinwrinkles.session.runtime.Session` (or
the viewer's model, which edits one) and, per frame, runs the CPU update
(pose, shrinkage, modulation, displacement, normals) and the draw through
:class:`skinwrinkles.render.renderer.Renderer`. Used by the ``render`` command
and the demo's rendered figures.
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import time
from typing import Any, Callable

import numpy as np
from numba import njit
from tqdm import tqdm

from skinwrinkles.render.camera import OrbitCamera
from skinwrinkles.render.renderer import Renderer
from skinwrinkles.render.skin_color import MATERIAL_KINDS, material_kind
from skinwrinkles.texture.uv import as_texture_space
from skinwrinkles.wrinkles.large_scale import WrinkleSet, fold_map
from skinwrinkles.session.runtime import Session, s_full_fine_of

__all__ = ["render_scene", "RenderResult", "carried_layout", "carried_kinds", "segment_medians"]


class RenderResult:
    """Images and timings of :func:`render_scene`.

    Attributes
    ----------
    images : list of (size, size, 3) uint8
    times : (frames,) float, the animation times rendered (s)
    update_s, draw_s : list of float
        Per frame: CPU update (pose, shrinkage, modulation, displacement,
        normals, vertex upload) and draw including the read-back, seconds.
    info : dict
        Mesh and setup facts (vertices, triangles, texture size, notes, GL renderer).
    """

    def __init__(self) -> None:
        self.images: list[np.ndarray] = []
        self.times: np.ndarray = np.zeros(0)
        self.update_s: list[float] = []
        self.draw_s: list[float] = []
        self.info: dict[str, Any] = {}

    def summary(self) -> dict[str, Any]:
        """Medians over the frames after the first (which compiles shaders).

        Returns
        -------
        dict of str to float or None
            ``fps``, ``median_frame_ms``, ``median_update_ms``, ``median_draw_ms``,
            ``first_frame_ms`` (milliseconds; None when nothing was drawn).
        """
        up = self.update_s[1:] or self.update_s
        dr = self.draw_s[1:] or self.draw_s
        mu = statistics.median(up) if up else 0.0
        md = statistics.median(dr) if dr else 0.0
        whole = [a + b for a, b in zip(up, dr)]
        mw = statistics.median(whole) if whole else 0.0
        return {"fps": 1.0 / mw if mw > 0 else None,
                "median_frame_ms": 1000 * mw,
                "median_update_ms": 1000 * mu,
                "median_draw_ms": 1000 * md,
                "first_frame_ms": 1000 * (self.update_s[0] + self.draw_s[0]) if self.draw_s else None}


@njit(cache=True)
def _medians(x, bounds, out):  # pragma: no cover (compiled)
    for i in range(bounds.shape[0] - 1):
        a, b = bounds[i], bounds[i + 1]
        if b > a:
            out[i] = np.median(x[a:b])


def segment_medians(parts: list) -> list:
    """The median of each array of ``parts`` (None for an empty one), in one compiled pass.

    What ``render.json`` keeps per frame and large wrinkle (its M); a Python loop of
    ``np.median`` over ~80 wrinkles cost more than the frame's whole update.

    Parameters
    ----------
    parts : list of 1-D float arrays

    Returns
    -------
    list of float or None
    """
    sizes = np.array([len(p) for p in parts], dtype=np.int64)
    bounds = np.r_[0, np.cumsum(sizes)].astype(np.int64)
    x = np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts]) if len(
        parts) else np.zeros(0)
    out = np.zeros(len(parts))
    _medians(x, bounds, out)
    return [float(v) if n else None for v, n in zip(out, sizes)]


def carried_layout(carried) -> tuple[np.ndarray, np.ndarray]:
    """The triangles of the carried parts to draw and their texture coordinates.

    The carried parts' coordinates sit off the height maps (v = -1, where the maps
    are flat), and u = -1 - kind tells the fragment shader what each part is
    (:func:`carried_kinds`: skin, sclera, iris, teeth, gums, lashes); see-through
    layers (eye occlusion, tear film) are left out, and an iris is painted on the
    front of each sclera (a production eyeball's iris is a texture, or a mesh behind
    a cornea that is part of the sclera).

    Parameters
    ----------
    carried : namespace
        :attr:`Session.carried_mesh`.

    Returns
    -------
    F : (q, 3) int ndarray
        The triangles to draw, into ``carried.V``.
    UV : (k, 2) float ndarray
        Per vertex.
    """
    F = np.asarray(carried.F, dtype=np.int64)
    fk = carried_kinds(carried)
    UV = np.full((len(carried.V), 2), -1.0)
    shown = fk >= 0
    for c in range(3):
        UV[F[shown, c], 0] = -1.0 - fk[shown]
    return F[shown], UV


def carried_kinds(carried) -> np.ndarray:
    """What each triangle of the carried parts is drawn as (:func:`carried_layout`'s choice).

    Its material's :func:`~skinwrinkles.render.skin_color.material_kind`, with the front
    of each sclera painted as its iris: a disc of 30 degrees about the eye's forward axis
    (+z, the bundled parts' forward). Exports give those triangles the iris colour too.

    Parameters
    ----------
    carried : namespace
        :attr:`Session.carried_mesh` (``V``, ``F``, ``materials``, ``face_material``).

    Returns
    -------
    (q,) int ndarray
        Per triangle, an index into :data:`~skinwrinkles.render.skin_color.MATERIAL_KINDS`,
        or -1 for a see-through layer that is not drawn.
    """
    F = np.asarray(carried.F, dtype=np.int64)
    fm = np.asarray(getattr(carried, "face_material", np.full(len(F), -1)), dtype=np.int64)
    kinds = np.array([material_kind(m) for m in getattr(carried, "materials", [])] + [0],
                     dtype=np.int64)
    fk = kinds[fm]                                   # -1 (no material) reads the spare 0
    # a production eyeball's iris is a texture (or a mesh behind its cornea): paint it on
    # the front of each sclera instead
    V = np.asarray(carried.V, dtype=np.float64)
    sclera, iris = MATERIAL_KINDS.index("sclera"), MATERIAL_KINDS.index("iris")
    for j in np.flatnonzero(kinds[:-1] == sclera):
        on = np.flatnonzero(fm == j)
        vi = np.unique(F[on])
        centre = V[vi].mean(axis=0)
        d = V[F[on]].mean(axis=1) - centre
        cos = d[:, 2] / np.maximum(np.linalg.norm(d, axis=1), 1e-12)
        fk[on[cos > np.cos(np.radians(30.0))]] = iris
    return fk


def render_scene(scene, frames: int | None = None, size: int | None = None,
                 texture_size: int | None = None, times=None, renderer=None,
                 model=None, keep_images: bool = True,
                 on_frame: Callable[[int, np.ndarray], None] | None = None,
                 progress: bool = False) -> RenderResult:
    """Render a scene's animation offscreen.

    Parameters
    ----------
    scene : skinwrinkles.scene.Scene
    frames : int, optional
        Default ``scene.animation.frames`` (1 for a scene without animation).
    size : int, optional
        Image size; default ``scene.render.size``.
    texture_size : int, optional
        Height-field size; default ``scene.fine.size``.
    times : sequence of float, optional
        Animation times to render instead of ``frames`` evenly spread ones.
    renderer : Renderer, optional
        Reuse a renderer (and its GL context).
    model : Session or ViewerModel, optional
        Reuse an already built runtime of ``scene`` (it is not rebuilt): anything
        with ``scene``, ``F``, ``UV``, ``wrap_u``, ``V_rest``, ``heights``,
        ``animated``, ``times(n)`` and ``frame_at(t)``.
    keep_images : bool
        Keep the images in the result (False: only pass them to ``on_frame``).
    on_frame : callable(k, image), optional
        Called with each frame as it is read back.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    RenderResult
    """
    t0 = time.perf_counter()
    own_model = model is None
    if own_model:
        model = Session(scene, size=texture_size)
    h = model.heights() if callable(model.heights) else model.heights
    if not h:  # nothing carved: flat skin
        blank = np.ones((int(texture_size or model.scene.fine.size),) * 2)
        h = [blank, blank.copy()]
    build_s = time.perf_counter() - t0
    params = model.scene.render
    if size is not None:
        params = dataclasses.replace(params, size=int(size))
    res = RenderResult()
    if times is None:
        n = frames if frames is not None else (model.scene.animation.frames if model.animated else 1)
        times = model.times(n)
    res.times = np.asarray(times, dtype=np.float64)
    own = renderer is None
    rend = Renderer(size=params.size) if own else renderer
    try:
        space = getattr(model, "rest_space", None)   # a Session's or a ViewerModel's
        space = as_texture_space(model.UV, model.wrap_u) if space is None else space
        # what part.select left out (eyes, teeth...): drawn beside the body, unwrinkled (its
        # UVs sit off the height maps, where they are flat; shrinkage 0)
        carried = getattr(model, "carried_mesh", None)
        n_body = len(model.V_rest)
        if carried is not None:
            cF, cUV = carried_layout(carried)
            rend.set_mesh(np.r_[model.F, cF + n_body], space.with_UV(np.r_[space.uv, cUV]))
        else:
            rend.set_mesh(model.F, space)
        # r of the fine wrinkles: [fine] r_fine (as the frame updater uses), else [animation]
        r_fine = float(getattr(model.scene.fine, "r_fine",
                               getattr(model.scene.animation, "r_fine", 0.5)))
        combine = getattr(model.scene.fine, "combine", "sum")
        rend.set_heights(h[0], h[1] if len(h) > 1 else None, r=r_fine,
                         combine=combine if combine in ("sum", "min") else "sum",
                         s_full=s_full_fine_of(model.scene, 2))
        # the folds' slopes per fragment (large_scale.fold_map), when the model has them
        ws = getattr(model, "wrinkles", None)
        with_folds = hasattr(rend, "set_folds")    # a renderer of this package's
        if with_folds:
            rend.set_folds(fold_map(ws)[0] if isinstance(ws, WrinkleSet) and ws.wrinkles
                           else None)
        cam = OrbitCamera.from_params(params, model.V_rest if carried is None
                                      else np.r_[model.V_rest, carried.V])
        it = res.times
        m_large: list[list] = []
        bar = None
        if progress:
            bar = tqdm(total=len(it), desc="render", unit="frame", file=sys.stderr)
        for k, t in enumerate(it):
            t1 = time.perf_counter()
            if hasattr(model, "last_state"):
                model.last_state = None
            fr = model.frame_at(float(t))
            st = getattr(model, "last_state", None)
            if st is not None and st.large_amplitude:
                m_large.append(segment_medians(st.large_amplitude))
            fold = getattr(fr, "fold", None)
            more = {"fold": fold} if with_folds and fold is not None else {}
            if carried is None:
                rend.update(fr.V, fr.N, fr.s_fine, **more)
            else:
                s = None if fr.s_fine is None else np.asarray(fr.s_fine, dtype=np.float64)
                if s is not None:
                    ax = 1 if (s.ndim == 2 and s.shape[0] != n_body) else 0
                    pad = list(s.shape)
                    pad[ax] = len(carried.V)
                    s = np.concatenate([s, np.zeros(pad)], axis=ax)
                cV = model.carried_at(t) if hasattr(model, "carried_at") else carried.V
                if more:
                    more["fold"] = (np.r_[fold[0], carried.N],
                                    np.r_[fold[1], np.zeros(len(carried.V))])
                rend.update(np.r_[fr.V, cV],
                            None if fr.N is None else np.r_[fr.N, carried.N], s, **more)
            t2 = time.perf_counter()
            rend.draw(params, cam, model.scene.skin)
            img = rend.read()
            t3 = time.perf_counter()
            res.update_s.append(t2 - t1)
            res.draw_s.append(t3 - t2)
            if keep_images:
                res.images.append(img)
            if on_frame is not None:
                on_frame(k, img)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        res.info = {"scene": model.scene.name, "vertices": int(len(model.V_rest)),
                    "triangles": int(len(model.F)), "size": int(params.size),
                    "texture_size": int(np.shape(h[0])[0]), "build_s": build_s,
                    "timings_s": dict(getattr(model, "timings", {})),
                    "notes": list(getattr(model, "notes", [])),
                    "gl_renderer": rend.gl_renderer(), "brdf": params.brdf,
                    "quality": getattr(params, "quality", "default"),
                    "shadows": bool(params.shadows), "bump": float(params.bump),
                    "bump_enabled": bool(params.bump_enabled)}
        if m_large:
            ws = getattr(model, "wrinkles", None)
            names = [w.name for w in ws.wrinkles] if ws is not None else []
            res.info["large_m"] = {
                "names": names if len(names) == len(m_large[0]) else [],
                "median_per_frame": m_large,
                "peak_median": [max((f[i] for f in m_large if f[i] is not None), default=None)
                                for i in range(len(m_large[0]))]}
    finally:
        if own:
            rend.release()
    return res
