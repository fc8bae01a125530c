"""The one scene runtime: a :class:`Session` turns a scene into everything a frame needs.

mesh -> texture space -> direction fields -> fine heights (carved per texture
size) -> refinement around the large wrinkles (with its interpolation matrix
P) -> the fields, skin weights and shape deltas carried onto the refined mesh
by P -> the WrinkleSet -> the rig and its keyframes, ``V(t)`` -> the
FrameUpdater -> a frame (V, N, s_fine) at time t or at rest.

Every stage is computed on first use and cached, so a command that needs only
the texture space pays only for that. The commands (``animate``, ``render``,
``export``, ``view``, ``large``, ``map``, ``fine``), the viewer's model and the
demo all build their scene here, so a scene means the same arrays everywhere.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp

import skinwrinkles.session.stages as stages
from skinwrinkles.core.errors import SceneError, UsageError
from skinwrinkles.core.units import UNIT_TO_MM
from skinwrinkles.dynamics.frame import FrameState, FrameUpdater, HeightModulator
from skinwrinkles.dynamics.modulation import R_FINE_DEFAULT, modulation
from skinwrinkles.mesh.geometry import vertex_normals
from skinwrinkles.motion.animation import (PRESETS, GltfRig, Rig, frame_times,
                                           point_cache_files, rig_of, sample)
from skinwrinkles.motion.gltf_motion import gltf_fix, read_gltf_motion
from skinwrinkles.scene import load_scene
from skinwrinkles.session.carving import CarvedScene, carve_scene, fine_heights_of
from skinwrinkles.wrinkles.generation import LargeResult, apply_large_wrinkles
from skinwrinkles.wrinkles.large_scale import LargeOptions, WrinkleSet
from skinwrinkles.wrinkles.refinement import RefineReport, carry, refine_mesh
from skinwrinkles.texture.uv import TextureSpace

__all__ = ["weld_seams", "Session", "FrameInputs", "Animator", "Refined", "fine_job", "r_fine_of",
           "with_preset", "build_animation", "FrameState", "snapshot_wrinkles"]


@dataclass
class FrameInputs:
    """What the renderer needs for one frame.

    Attributes
    ----------
    V : (n, 3) ndarray
        Displaced, deformed positions, mm.
    N : (n, 3) ndarray
        Their unit normals.
    s_fine : (2, n) ndarray
        Per-vertex shrinkage of each fine field (zeros at rest).
    fold : ((n, 3), (n,)) ndarrays or None
        The undisplaced normals and the large wrinkles' amplitude per vertex
        (``FrameState.fold``), for the renderer's per-pixel fold shading
        (:meth:`skinwrinkles.render.renderer.Renderer.set_folds`); None without
        large wrinkles.
    """

    V: np.ndarray
    N: np.ndarray
    s_fine: np.ndarray
    fold: Any = None


@dataclass
class Refined:
    """The rest mesh drawn and animated: the body refined around the large wrinkles.

    Attributes
    ----------
    V : (n, 3) ndarray
        Vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray
        Texture coordinates.
    P : (n, n0) scipy.sparse.csr_matrix
        Interpolation from the body's vertices (the identity when nothing was refined).
    report : RefineReport or None
        :class:`~skinwrinkles.wrinkles.refinement.RefineReport` (None when not refined).
    """

    V: np.ndarray
    F: np.ndarray
    UV: np.ndarray
    P: sp.csr_matrix
    report: RefineReport | None = None


class Animator:
    """``V(t)``: the deformed, undisplaced positions (n, 3), mm, at time ``t`` seconds.

    Parameters
    ----------
    rig : callable(Keyframe) -> (n, 3) ndarray
        The rig (:func:`~skinwrinkles.motion.animation.rig_of`).
    keys : list of Keyframe
        The keyframes, in time order.
    spec : AnimationSpec
        The scene's ``[animation]`` (interpolation, loop).

    Attributes
    ----------
    duration : float
        Seconds from the first keyframe to the last.
    """

    def __init__(self, rig: Callable[[Any], np.ndarray], keys: list, spec) -> None:
        self.rig, self.keys, self.spec = rig, keys, spec
        self.duration = float(max(keys[-1].time - keys[0].time, 0.0)) if keys else 0.0

    def __call__(self, t: float) -> np.ndarray:
        key = sample(self.keys, float(t), self.spec.interpolation, loop=bool(self.spec.loop))
        return np.asarray(self.rig(key), dtype=np.float64)


def r_fine_of(scene) -> float:
    """r of Equation 5 for the scene's fine wrinkles: ``[fine] r_fine`` (paper: 0.5).

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    float
        In [0, 1].
    """
    return float(getattr(scene.fine, "r_fine", R_FINE_DEFAULT))


def s_full_fine_of(scene, k: int) -> list[float]:
    """``s_full`` of the scene's first ``k`` fine fields (``[[field]] s_full``; 1 if unset)."""
    vals = [float(getattr(f, "s_full", 1.0)) for f in (scene.field or [])][:k]
    return vals + [1.0] * (k - len(vals))


def with_preset(scene, preset: str | None):
    """``scene`` with its animation set to a named preset (``fist``, ``smile``, ...).

    A scene without animation gets the preset's kind.

    Parameters
    ----------
    scene : Scene
        The scene.
    preset : str or None
        The preset; None or ``""`` leaves the scene as it is.

    Returns
    -------
    Scene
        A copy with the preset (``scene`` itself when none is given).

    Raises
    ------
    UsageError
        An unknown preset or one of another kind than the scene's animation.
    """
    if not preset:
        return scene
    spec = scene.animation
    kind = spec.kind
    kinds = [k for k, v in PRESETS.items() if preset in v]
    if not kinds:
        raise UsageError(f"unknown preset '{preset}'", place="--preset",
                         fix="use one of " + ", ".join(sorted({p for v in PRESETS.values()
                                                                for p in v})))
    if kind != "none" and kind not in kinds:
        raise UsageError(f"preset '{preset}' is not a {kind} animation, which this scene is",
                         place="--preset", fix="use one of " + ", ".join(PRESETS[kind]))
    if kind == "none":
        kind = kinds[0]
    new = dataclasses.replace(spec, kind=kind, preset=preset)
    new.validate()
    return dataclasses.replace(scene, animation=new)


def fine_job(scene, body, ts, size: int, fields: list | None = None,
             progress: Callable[[float], None] | None = None) -> tuple[list, list]:
    """Direction fields and fine height fields of a scene (the one carving recipe).

    A scene with ``[multipart]`` is carved after the part it names and its
    fields are the ones that carving used (Section 5.4); otherwise the fields
    are interpolated over ``body`` (or ``fields`` when given) and carved.
    Used by :class:`Session` and by the viewer's background re-carving, so both
    give identical arrays.

    Parameters
    ----------
    scene : Scene
        The scene.
    body : stages.Body
        Its body part.
    ts : TextureSpace
        The body's texture space.
    size : int
        Texture side in pixels.
    fields : list of (n0, 2) ndarray, optional
        Direction fields to carve (default: the scene's).
    progress : callable(float), optional
        Called with the fraction done, in [0, 1].

    Returns
    -------
    fields : list of (n0, 2) float64 ndarray
        Direction fields, texture space.
    heights : list of (size, size) float64 ndarray
        Height fields, 1 = untouched skin.
    """
    mp = getattr(scene, "multipart", None)
    if mp is not None and getattr(mp, "enabled", False):
        cs = carve_scene(scene, size=size,
                         progress=None if progress is None else (lambda label, f: progress(f)))
        return ([np.asarray(f, dtype=np.float64) for f in cs.part.fields],
                [np.asarray(r.height, dtype=np.float64) for r in cs.part.results])
    if fields is None:
        fields = stages.direction_fields_of(scene, body, ts)
    heights = fine_heights_of(scene, body, ts, fields, size=size, progress=progress)
    return ([np.asarray(f, dtype=np.float64) for f in fields],
            [np.asarray(h, dtype=np.float64) for h in heights])


class Session:
    """A scene's runtime, built lazily stage by stage and cached.

    Parameters
    ----------
    scene : skinwrinkles.scene.Scene
        Used as given (not copied): an editor that changes it calls
        :meth:`invalidate` for the stages the change touches.
    size : int, optional
        Texture size of the fine height fields (default the scene's ``fine.size``).
    carve : bool
        False: :meth:`heights` is empty (meshes and shrinkage only, much faster).
    progress : callable(float), optional
        Carving progress.

    Attributes (each computed on first use)
    ----------
    body, texture_space (ts), uv0, wrap_u : the body part and its texture space.
    fields : list of (n0, 2), the direction fields over the body mesh.
    refined : :class:`Refined`; V, F, UV, P : its rest mesh and interpolation.
    mesh_fields, weights, targets, attributes : per-vertex data on the refined
        mesh, each ``P @`` the body's.
    wrinkles : the WrinkleSet (None without large wrinkles).
    animator : :class:`Animator` (None for ``kind = "none"``); rig, keys, duration.
    updater : the FrameUpdater of the scene's fields and wrinkles.
    timings : seconds per stage built; notes : what could not be set up.
    """

    def __init__(self, scene, size: int | None = None, carve: bool = True,
                 progress: Callable[[float], None] | None = None) -> None:
        self.scene = scene
        self.size = int(size or scene.fine.size)
        self.carve = bool(carve)
        self.progress = progress
        self.timings: dict[str, float] = {}
        self.notes: list[str] = []
        self._heights: dict[int, list[np.ndarray]] = {}
        self._fine: dict[int, tuple[list, list]] = {}
        self._modulators: dict[int, HeightModulator | None] = {}
        self.last_state: FrameState | None = None   # the last animated frame's full state

    @classmethod
    def of(cls, scene_or_name, size: int | None = None, preset: str | None = None,
           carve: bool = True) -> "Session":
        """A session of a scene, a scene file or a bundled scene name (with a preset).

        Parameters
        ----------
        scene_or_name : Scene, str or path-like
            The scene, a scene file or a bundled scene's name (``"hand"``).
        size : int, optional
            Texture side in pixels (default ``fine.size``).
        preset : str, optional
            An animation preset (:func:`with_preset`).
        carve : bool
            Carve the fine-scale furrows (False: large wrinkles and motion only).

        Returns
        -------
        Session
            Nothing computed yet; each stage is built when first asked for.

        Examples
        --------
        >>> from skinwrinkles.session import Session
        >>> s = Session.of("hand", size=64)    # doctest: +SKIP
        >>> s.heights()[0].shape               # doctest: +SKIP
        (64, 64)
        """
        scene = load_scene(scene_or_name) if isinstance(scene_or_name, (str, Path)) \
            else scene_or_name
        return cls(with_preset(scene, preset), size=size, carve=carve)

    def _timed(self, key: str, t0: float) -> None:
        self.timings[key] = self.timings.get(key, 0.0) + time.perf_counter() - t0

    def invalidate(self, *names: str) -> None:
        """Forget cached stages, which are then rebuilt when next asked for.

        Parameters
        ----------
        *names : str
            ``"animation"``, ``"updater"``, ``"heights"``, ``"wrinkles"``.
        """
        groups = {"animation": ("rig", "keys", "animator"), "updater": ("updater",),
                  "wrinkles": ("wrinkles", "updater"),
                  "heights": ()}
        for name in names:
            if name == "heights":
                self._heights.clear()
                self._fine.clear()
                self._modulators.clear()
            for attr in groups.get(name, (name,)):
                self.__dict__.pop(attr, None)

    # ------------------------------------------------------ body, texture space, fields
    @cached_property
    def body(self) -> stages.Body:
        t0 = time.perf_counter()
        b = stages.load_body(self.scene)
        self._timed("load", t0)
        return b

    @cached_property
    def texture_space(self):
        body = self.body
        t0 = time.perf_counter()
        ts = stages.texture_space_of(self.scene, body)
        self._timed("map", t0)
        return ts

    @property
    def ts(self):
        return self.texture_space

    @property
    def uv0(self) -> np.ndarray:
        """The body's texture coordinates (n0, 2)."""
        return np.asarray(self.texture_space.uv, dtype=np.float64)

    @property
    def wrap_u(self) -> bool:
        return bool(getattr(self.texture_space, "wrap_u", False))

    @property
    def rest_space(self) -> TextureSpace:
        """The TextureSpace of the rest (refined) mesh: :attr:`UV` with the body's ``wrap_u``."""
        return self.texture_space.with_UV(self.UV)

    @property
    def part(self):
        return self.body.part

    @cached_property
    def fields(self) -> list[np.ndarray]:
        """The direction fields over the body mesh, (n0, 2) each; [] without ``[[field]]``.

        A multi-part scene's fields are those its carving starts from (Section 5.4).
        """
        if not self.scene.field:
            return []
        if getattr(self.scene.multipart, "enabled", False):
            return self.fine(self.size)[0]
        body, ts = self.body, self.texture_space
        t0 = time.perf_counter()
        out = [np.asarray(f, dtype=np.float64) for f in stages.direction_fields_of(self.scene, body, ts)]
        self._timed("fields", t0)
        return out

    # --------------------------------------------------------------- fine heights
    def fine(self, size: int | None = None,
             progress: Callable[[float], None] | None = None) -> tuple[list, list]:
        """Direction fields and fine height fields at texture size ``size``, carved once per size.

        Parameters
        ----------
        size : int, optional
            Texture side in pixels (default ``fine.size``).
        progress : callable(float), optional
            Called with the fraction done, in [0, 1].

        Returns
        -------
        fields : list of (n0, 2) float ndarray
            Direction fields on the body, texture space.
        heights : list of (size, size) float ndarray
            Height fields, 1 = untouched skin.
        """
        size = int(size or self.size)
        if size not in self._fine:
            body, ts = self.body, self.texture_space
            given = None
            if not getattr(self.scene.multipart, "enabled", False):
                given = self.fields
            t0 = time.perf_counter()
            self._fine[size] = fine_job(self.scene, body, ts, size, fields=given,
                                        progress=progress or self.progress)
            self._timed("carving", t0)
        return self._fine[size]

    def heights(self, size: int | None = None,
                progress: Callable[[float], None] | None = None) -> list[np.ndarray]:
        """The fine height fields, one per direction field.

        Parameters
        ----------
        size : int, optional
            Texture side in pixels (default ``fine.size``).
        progress : callable(float), optional
            Called with the fraction done, in [0, 1].

        Returns
        -------
        list of (size, size) float ndarray
            1 = untouched skin; [] when the session does not carve.
        """
        if not self.carve or not self.scene.field:
            return []
        return self.fine(size, progress)[1]

    def height_modulator(self, size: int | None = None) -> HeightModulator | None:
        """Per-frame modulated, superimposed heights (Equations 4 and 5) on the CPU.

        Parameters
        ----------
        size : int, optional
            Texture side in pixels (default ``fine.size``).

        Returns
        -------
        HeightModulator or None
            None when the session does not carve.
        """
        size = int(size or self.size)
        if size not in self._modulators:
            h = self.heights(size)
            self._modulators[size] = HeightModulator(
                self.rest_space, self.F, h,
                combine=getattr(self.scene.fine, "combine", "sum"),
                s_full=s_full_fine_of(self.scene, len(h))) if h else None
        return self._modulators[size]

    def carved(self, size: int | None = None, seed: int | None = None,
               progress: Callable[[str, float], None] | None = None) -> CarvedScene:
        """The full carving record (timings, seam, the first part of a multi-part scene).

        Parameters
        ----------
        size : int, optional
            Texture side in pixels (default ``fine.size``).
        seed : int, optional
            Overrides ``scene.seed``.
        progress : callable(label, fraction), optional
            Called with the phase's name and the fraction done.

        Returns
        -------
        CarvedScene
            As :func:`~skinwrinkles.session.carving.carve_scene` gives it.
        """
        return carve_scene(self.scene, size=size, seed=seed, progress=progress)

    # ------------------------------------------------------------ refined mesh
    @cached_property
    def refined(self) -> Refined:
        """The body refined around the scene's large wrinkles (as it opened), with P."""
        body, uv = self.body, self.uv0
        V, F = np.asarray(body.V, dtype=np.float64), np.asarray(body.F, dtype=np.int64)
        large = self.scene.large
        if not large.wrinkles or not getattr(large, "refine", False):
            return Refined(V, F, uv, sp.identity(len(V), dtype=np.float64, format="csr"))
        rep = RefineReport()
        t0 = time.perf_counter()
        V2, F2, UV2, _, P = refine_mesh(V, F, self.texture_space.with_UV(uv), large.wrinkles,
                                        large, report=rep, return_interpolation=True)
        self._timed("refinement", t0)
        return Refined(np.asarray(V2, dtype=np.float64), np.asarray(F2, dtype=np.int64),
                       np.asarray(UV2, dtype=np.float64), P, rep)

    @property
    def V(self) -> np.ndarray:
        """The rest mesh's vertices (n, 3) mm, refined (undisplaced)."""
        return self.refined.V

    V_rest = V

    @property
    def F(self) -> np.ndarray:
        return self.refined.F

    @property
    def UV(self) -> np.ndarray:
        return self.refined.UV

    @property
    def P(self) -> sp.csr_matrix:
        """The interpolation (n, n0) from the body's vertices to the rest mesh's."""
        return self.refined.P

    def carry(self, a: np.ndarray) -> np.ndarray:
        """A per-vertex array of the body mesh carried onto the rest mesh: ``P @ a``.

        Parameters
        ----------
        a : (n0, ...) ndarray
            Values per body vertex.

        Returns
        -------
        (n, ...) ndarray
            Values per rest-mesh (refined) vertex.
        """
        return carry(self.P, a)

    @cached_property
    def carried_mesh(self) -> SimpleNamespace | None:
        """What ``part.select`` left out, drawn as it is (unwrinkled, at rest), or None.

        A namespace of ``V`` (k, 3) mm, ``F`` (q, 3), ``UV`` (k, 2) or None (the file's,
        split at its seams) and ``N`` (k, 3): normals of the file's welded surface, so
        the border with the wrinkled part shades smoothly; ``materials`` (the file's
        ``material:`` names among them) and ``face_material`` (q,), each triangle's
        index into them (-1: none). Renderers draw it beside the
        body (eyes, teeth and the back of the head with a selected face).
        """
        c = getattr(self.body, "carried", None)
        if not c:
            return None
        mesh = self.body.mesh
        N = vertex_normals(mesh.V, mesh.F)[np.asarray(c["vertex_ids"], dtype=np.int64)]
        return SimpleNamespace(V=np.asarray(c["V"], dtype=np.float64),
                               F=np.asarray(c["F"], dtype=np.int64), UV=c["UV"], N=N,
                               groups=list(c["groups"]),
                               materials=list(c.get("materials", [])),
                               face_material=np.asarray(c.get("face_material",
                                                              np.full(len(c["F"]), -1))))

    @cached_property
    def carried_targets(self) -> dict[str, np.ndarray]:
        """Offsets of :attr:`carried_mesh`'s vertices in each shape of ``animation.target_set``.

        The carried parts (eyes, teeth, the back of the head) move with the file's shapes
        (a jaw opening moves the lower teeth, a brow raise the scalp), so the border with
        the wrinkled part does not open; empty when nothing is carried or no set is given.
        """
        c, spec = getattr(self.body, "carried", None), self.scene.animation
        if not c or spec.kind != "blendshapes" or not getattr(spec, "target_set", ""):
            return {}
        return stages.shape_set_of(self.scene, self.body, spec.target_set,
                                   vertex_ids=np.asarray(c["vertex_ids"], dtype=np.int64))

    def carried_at(self, t: float) -> np.ndarray | None:
        """:attr:`carried_mesh`'s vertices posed at time ``t`` (by the shape set), mm.

        Parameters
        ----------
        t : float
            Time, seconds.

        Returns
        -------
        (k, 3) float ndarray or None
            None when nothing is carried; the rest positions when they do not move.
        """
        cm = self.carried_mesh
        if cm is None:
            return None
        T = self.carried_targets
        if not T or self.animator is None:
            return cm.V
        spec = self.scene.animation
        key = sample(self.keys, float(t), spec.interpolation, loop=bool(spec.loop))
        V = np.array(cm.V, dtype=np.float64)
        for name, w in (getattr(key, "shapes", None) or {}).items():
            if name in T and w:
                V += float(w) * T[name]
        return V

    @cached_property
    def mesh_fields(self) -> list[np.ndarray]:
        """The direction fields on the rest mesh, (n, 2) each."""
        return [self.carry(f) for f in self.fields]

    @cached_property
    def body_attributes(self) -> dict[str, np.ndarray]:
        """Skin weights (``weights``) and shape deltas (``target:<name>``) of the body mesh."""
        att: dict[str, np.ndarray] = {}
        part = self.body.part
        W = getattr(part, "weights", None)
        if W is not None and np.size(W):
            att["weights"] = np.asarray(W, dtype=np.float64)
        for name, d in (getattr(part, "targets", None) or {}).items():
            att[f"target:{name}"] = np.asarray(d, dtype=np.float64)
        if getattr(self.scene.animation, "target_set", ""):
            for name, d in stages.shape_set_of(self.scene, self.body,
                                               self.scene.animation.target_set).items():
                att[f"target:{name}"] = d
        for name, file in (getattr(self.scene.animation, "targets", None) or {}).items():
            # target shapes as files: their offsets from the body, carried like the part's own
            V = stages.shape_of(self.scene, self.body, file, f"animation.targets.{name}")
            att[f"target:{name}"] = V - self.body.V
        return att

    @cached_property
    def attributes(self) -> dict[str, np.ndarray]:
        """:attr:`body_attributes` on the rest mesh."""
        return {k: self.carry(a) for k, a in self.body_attributes.items()}

    @property
    def weights(self) -> np.ndarray | None:
        return self.attributes.get("weights")

    @property
    def targets(self) -> dict[str, np.ndarray] | None:
        t = {k[len("target:"):]: a for k, a in self.attributes.items() if k.startswith("target:")}
        return t or None

    @cached_property
    def normals_rest(self) -> np.ndarray:
        """Unit vertex normals (n, 3) of the undisplaced rest mesh."""
        return vertex_normals(self.V, self.F)

    @cached_property
    def wrinkles(self):
        """The large wrinkles' WrinkleSet over the rest mesh, or None."""
        V, F = self.V, self.F
        t0 = time.perf_counter()
        ws = stages.wrinkle_set_of(self.scene, V, F, self.rest_space)
        self._timed("wrinkles", t0)
        return ws

    def large_result(self, options: LargeOptions | None = None) -> LargeResult:
        """Section 6 in one call on the body (``large`` command): refined, then displaced.

        Parameters
        ----------
        options : LargeOptions, optional
            Overrides the scene's ``[large]`` (e.g. ``refine = False``).

        Returns
        -------
        LargeResult
            The refined mesh, its displacement (mm) and the refinement report.
        """
        res = apply_large_wrinkles(self.body.V, self.body.F, self.texture_space.with_UV(self.uv0),
                                   self.scene.large if options is None else options,
                                   attributes=self.body_attributes)
        if getattr(self.body, "weld", None) is not None:
            res = weld_seams(res)
        return res

    # ---------------------------------------------------------------- animation
    @property
    def animated(self) -> bool:
        """The scene has an animation (``[animation] kind`` is not none)."""
        return getattr(self.scene.animation, "kind", "none") not in ("none", "", None)

    @cached_property
    def rig(self) -> Rig:
        """The rig over the rest mesh (bones, muscles or blend shapes), with carried weights."""
        spec, part, V = self.scene.animation, self.body.part, self.V
        t0 = time.perf_counter()
        kind = spec.kind
        weights = self.weights if (part is not None and kind == "skeleton") else None
        targets = self.targets if (kind == "blendshapes" and
                                   (part is not None or spec.targets or spec.target_set)) else None
        landmarks = None
        if spec.landmarks:   # points in the file's unit; the body is in mm
            scale = UNIT_TO_MM["mm" if self.scene.part.bundled else self.scene.part.unit]
            landmarks = {k: np.asarray(p, dtype=np.float64) * scale
                         for k, p in spec.landmarks.items()}
        file_rig = self._gltf_rig()
        if file_rig is not None:
            self._timed("rig", t0)
            return file_rig
        rig = rig_of(spec, part, V, weights=weights, targets=targets,
                     muscles_on=self.body.V if part is None else part.V,
                     cache=self._cache_frames(), landmarks=landmarks)
        self._timed("rig", t0)
        return rig

    def _gltf_rig(self):
        """The glTF file's own motion when the scene plays or keys it; else None."""
        spec, part = self.scene.animation, self.body.part
        mesh = str(getattr(self.scene.part, "mesh", "") or "")
        gltf = part is None and mesh.lower().endswith((".gltf", ".glb"))
        if spec.kind == "file" and not gltf:
            raise SceneError('kind = "file" plays a glTF file\'s own animation; the part is '
                             f"{'a bundled part' if part is not None else 'not a glTF file'}",
                             place="animation.kind",
                             fix='use part.mesh = "FILE.glb", or kind = "cache" / "blendshapes" '
                                 "with animation.targets")
        if (not gltf or spec.kind not in ("file", "skeleton", "blendshapes") or spec.targets
                or spec.target_set):
            return None
        motion = read_gltf_motion(self.scene.folder / mesh)
        if spec.kind == "skeleton" and not motion.has_skin:
            raise SceneError(f"{mesh} has no skin", place="animation.kind",
                             fix=gltf_fix(motion))
        if spec.kind == "blendshapes" and not motion.target_names:
            raise SceneError(f"{mesh} has no morph targets", place="animation.kind",
                             fix=gltf_fix(motion))
        clip = motion.clip_index(spec.clip) if spec.kind == "file" else 0
        idx = motion.on(self.body.V)
        rest = motion.positions(None)[idx]

        def offsets(P: np.ndarray) -> np.ndarray:
            return self.carry(P[idx] - rest)
        return GltfRig(self.V, motion, offsets, kind=spec.kind, clip=clip)

    def _cache_frames(self):
        """For a point cache: (offset of frame k on the rest mesh, number of files); else None."""
        spec = self.scene.animation
        if spec.kind != "cache":
            return None
        files = point_cache_files(spec.cache, self.scene.folder)
        body_V = self.body.V

        @lru_cache(maxsize=4)   # frames are played in order: keep the two around t
        def delta(k: int) -> np.ndarray:
            V = stages.shape_of(self.scene, self.body, str(files[k]), "animation.cache")
            return self.carry(V - body_V)
        return delta, len(files)

    @cached_property
    def keys(self) -> list:
        return self.rig.keyframes(self.scene.animation)

    @cached_property
    def animator(self) -> Animator | None:
        """``V(t)`` of the rest mesh, or None when the scene does not move."""
        if not self.animated:
            return None
        return Animator(self.rig, self.keys, self.scene.animation)

    @property
    def duration(self) -> float:
        a = self.animator
        return 0.0 if a is None else a.duration

    def deformed(self, t: float) -> np.ndarray:
        """The rest mesh animated to time ``t`` (undisplaced).

        Parameters
        ----------
        t : float
            Time, seconds.

        Returns
        -------
        (n, 3) float ndarray
            Positions, mm.
        """
        a = self.animator
        if a is None:
            return self.V
        return a(t)

    def times(self, frames: int | None = None) -> np.ndarray:
        """The animation times of ``frames`` frames.

        Parameters
        ----------
        frames : int, optional
            Number of frames (default the scene's ``animation.frames``).

        Returns
        -------
        (frames,) float ndarray
            Seconds, increasing.
        """
        if not self.animated:
            return np.zeros(int(frames or 1))
        return np.asarray(frame_times(self.scene.animation, self.keys, frames), dtype=np.float64)

    # ---------------------------------------------------------------- the frame
    @property
    def r_fine(self) -> float:
        return r_fine_of(self.scene)

    def make_updater(self, fields: list | None = None, wrinkles=None, r_fine: float | None = None,
                     threads: int = 1) -> FrameUpdater:
        """A FrameUpdater of the rest mesh for given fields and wrinkles.

        Defaults are the session's :attr:`mesh_fields`, :attr:`wrinkles` and ``r_fine``;
        an editor passes snapshots of its edited ones.

        Parameters
        ----------
        fields : list of (n, 2) ndarray, optional
            Direction fields on the rest mesh, texture space.
        wrinkles : WrinkleSet or snapshot, optional
            The large-scale wrinkles.
        r_fine : float, optional
            r of Equation 5 for the fine wrinkles.
        threads : int
            Worker threads of the per-frame update.

        Returns
        -------
        FrameUpdater
            Its ``update(V)`` gives a frame's state.
        """
        fields = self.mesh_fields if fields is None else fields
        u = FrameUpdater(self.V, self.F, self.rest_space, fields=fields,
                         r_fine=self.r_fine if r_fine is None else r_fine,
                         wrinkles=self.wrinkles if wrinkles is None else wrinkles,
                         threads=threads, s_full_fine=s_full_fine_of(self.scene, len(fields)),
                         # a body split at its UV seams: one surface, welded each frame
                         weld=getattr(self.body, "weld", None) is not None)
        return u

    @cached_property
    def updater(self) -> FrameUpdater:
        """The per-frame updater (shrinkage, modulation, displacement, normals)."""
        fields, ws = self.mesh_fields, self.wrinkles
        t0 = time.perf_counter()
        u = self.make_updater(fields, snapshot_wrinkles(ws))
        self._timed("updater", t0)
        return u

    def state(self, t: float = 0.0) -> FrameState:
        """The FrameUpdater's full result at time ``t``.

        Parameters
        ----------
        t : float
            Time, seconds.

        Returns
        -------
        FrameState
            Positions, normals, shrinkage (``s_large``, ``s_fine``) and timings.
        """
        return self.updater.update(self.deformed(t))

    def rest_frame(self, V: np.ndarray | None = None, wrinkles=None) -> FrameInputs:
        """A frame without shrinkage: every large wrinkle displaced by M(0) S = r S.

        Parameters
        ----------
        V : (n, 3) ndarray, optional
            Positions, mm; default the rest mesh (then its normals are cached).
        wrinkles : WrinkleSet or snapshot, optional
            Default the session's (an editor passes its edited set).

        Returns
        -------
        FrameInputs
            What the renderer draws.
        """
        ws = self.wrinkles if wrinkles is None else wrinkles
        if V is None:
            V, N = self.V, self.normals_rest
        else:
            V = np.asarray(V, dtype=np.float64)
            N = vertex_normals(V, self.F)
        if ws is not None:
            amp = [float(modulation(0.0, w.r)) for w in ws.wrinkles]
            V0, V = V, ws.displace(V, N, amplitude=amp)
            N = vertex_normals(V, self.F)
            if isinstance(ws, WrinkleSet):   # the folds' own slopes, not the facets
                fold = (N.copy(), np.zeros(len(V)))
                N = ws.fold_normals().apply(V0, amplitude=amp, N=N, base_out=fold[0],
                                            amplitude_out=fold[1])
                return FrameInputs(V, N, np.zeros((2, len(V))), fold)
        return FrameInputs(V, N, np.zeros((2, len(V))))

    def frame(self, t: float | None = None) -> FrameInputs:
        """The renderer's inputs at time ``t``.

        Posed through the updater when animated, else (or with ``t=None`` on a
        still scene) the rest frame.

        Parameters
        ----------
        t : float, optional
            Time, seconds.

        Returns
        -------
        FrameInputs
            What the renderer draws.
        """
        if not self.animated:
            return self.rest_frame()
        st = self.state(0.0 if t is None else float(t))
        self.last_state = st      # what render_scene summarises (M per large wrinkle)
        return FrameInputs(np.asarray(st.V), np.asarray(st.N), np.asarray(st.s_fine),
                           getattr(st, "fold", None))

    frame_at = frame

    def prepare(self, heights: bool = True) -> "Session":
        """Build every stage now (what ``animate`` times as its preparation).

        Parameters
        ----------
        heights : bool
            Carve the fine height fields too.

        Returns
        -------
        Session
            ``self``, for chaining.
        """
        if heights:
            self.heights()
        _ = self.mesh_fields, self.attributes, self.wrinkles, self.keys, self.updater
        return self


def weld_seams(res: LargeResult) -> LargeResult:
    """A large-wrinkle result on a mesh split at UV seams, made whole again at the seams.

    The split copies of one surface point (equal rest positions, refined or not) get one
    displaced position, their mean, and one normal, the normalised mean: the welded
    surface's, so the seams of ``wrinkled`` have no gap and their normals agree.

    Parameters
    ----------
    res : LargeResult
        As :func:`~skinwrinkles.wrinkles.generation.apply_large_wrinkles` gives it.

    Returns
    -------
    LargeResult
        The same, with ``wrinkled`` and ``normals`` equal on every seam's copies.
    """
    _, inv = np.unique(np.asarray(res.V, dtype=np.float64), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    W = stages.weld_moved(res.wrinkled, inv)
    N = stages.weld_moved(res.normals, inv)
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    return dataclasses.replace(res, wrinkled=W, normals=N)


def snapshot_wrinkles(ws):
    """What a FrameUpdater reads of a WrinkleSet, copied (safe to use from another thread).

    Parameters
    ----------
    ws : WrinkleSet or None
        The large-scale wrinkles.

    Returns
    -------
    snapshot or None
        None when ``ws`` is None.
    """
    if ws is None:
        return None
    return SimpleNamespace(ids=list(ws.ids), profile=list(ws.profile), tangent=list(ws.tangent),
                           wrinkles=list(ws.wrinkles),
                           fold=ws.fold_normals() if isinstance(ws, WrinkleSet) else None)


def build_animation(scene_or_name, preset: str | None = None, size: int | None = None,
                    carve: bool = True, progress=None, for_bench: bool = False):
    """A scene (or bundled name) with a preset, its Session built for animation.

    Parameters
    ----------
    scene_or_name : Scene, str or path-like
        The scene, a scene file or a bundled scene's name.
    preset : str, optional
        An animation preset (:func:`with_preset`).
    size : int, optional
        Texture side in pixels (default ``fine.size``).
    carve : bool
        Carve the fine-scale furrows.
    progress : callable(str), optional
        Called with a line per step.
    for_bench : bool
        Return what ``benchmarks/bench_frame.py`` times instead.

    Returns
    -------
    Session or types.SimpleNamespace
        The prepared session; with ``for_bench`` a namespace with V, F, UV,
        wrap_u, W, skeleton, fields, wrinkles, rotations.
    """
    scene = load_scene(scene_or_name) if isinstance(scene_or_name, (str, Path)) else scene_or_name
    scene = with_preset(scene, preset)
    s = Session(scene, size=size, carve=carve and not for_bench, progress=progress).prepare()
    if not for_bench:
        return s
    if s.rig.kind != "skeleton":
        raise ValueError("the benchmark needs a skeleton animation")
    mid = sample(s.keys, 0.5 * (s.keys[0].time + s.keys[-1].time))
    return SimpleNamespace(V=s.V, F=s.F, UV=s.UV, wrap_u=s.wrap_u,
                           W=s.rig.weights, skeleton=s.rig.skeleton, fields=s.mesh_fields,
                           wrinkles=s.wrinkles, rotations=mid.rotations,
                           source=f"scene '{scene.name}' (refined)")
