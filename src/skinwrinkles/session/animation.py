"""A scene ready to animate: its refined rest mesh, rig and per-frame updater (Section 7)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

import skinwrinkles.session.stages as stages
from skinwrinkles.dynamics.frame import FrameUpdater
from skinwrinkles.dynamics.modulation import R_FINE_DEFAULT
from skinwrinkles.motion.animation import Rig, frame_times, rig_of, sample
from skinwrinkles.session.carving import fine_heights_of
from skinwrinkles.wrinkles.large_scale import WrinkleSet
from skinwrinkles.wrinkles.refinement import refine_mesh

__all__ = ["AnimatedScene", "prepare_animation", "r_fine_of"]


@dataclass
class AnimatedScene:
    """Everything a scene needs per frame, built once by :func:`prepare_animation`.

    V, F, UV : the (refined) rest mesh and its texture space; wrap_u.
    fields : list of (n, 2) fine direction fields on it; heights : their height
    images (may be empty when not carved); wrinkles : the WrinkleSet or None;
    rig : :class:`Rig`; keys : the keyframes; updater : frame.FrameUpdater;
    timings : seconds per preparation stage.
    """

    scene: object
    V: np.ndarray
    F: np.ndarray
    UV: np.ndarray
    wrap_u: bool
    fields: list
    heights: list
    wrinkles: object
    rig: Rig
    keys: list
    updater: object
    part: object = None
    timings: dict = field(default_factory=dict)

    def deformed(self, t: float) -> np.ndarray:
        """The rest mesh animated to time ``t`` (undisplaced), (n, 3)."""
        spec = self.scene.animation
        return self.rig(sample(self.keys, t, spec.interpolation, spec.loop))

    def times(self, frames: int | None = None) -> np.ndarray:
        return frame_times(self.scene.animation, self.keys, frames)


def r_fine_of(scene) -> float:
    """r of Equation 5 for the scene's fine wrinkles: ``[fine] r_fine`` (paper: 0.5)."""
    return float(getattr(scene.fine, "r_fine", R_FINE_DEFAULT))


def prepare_animation(scene, size: int | None = None, carve: bool = True,
                      progress=None) -> AnimatedScene:
    """Run a scene's static stages and build its rig and per-frame updater.

    mesh -> texture space -> direction fields -> (carving) -> refinement around
    the large wrinkles (skin weights, shape deltas and the fine fields are
    interpolated onto the new vertices) -> WrinkleSet -> rig -> FrameUpdater.

    Parameters
    ----------
    scene : Scene
    size : int, optional
        Height-image size (default the scene's ``fine.size``).
    carve : bool
        Carve the fine height fields (seconds); False leaves ``heights`` empty.
    progress : callable(float), optional
        Carving progress.
    """
    t = {}
    t0 = time.perf_counter()
    body = stages.load_body(scene)
    ts = stages.texture_space_of(scene, body)
    t["mesh_and_texture_space"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fields = stages.direction_fields_of(scene, body, ts) if scene.field else []
    t["direction_fields"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    heights = (fine_heights_of(scene, body, ts, fields, size=size, progress=progress)
               if carve and fields else [])
    t["carving"] = time.perf_counter() - t0
    part = body.part
    spec = scene.animation
    V, F, UV = body.V, body.F, ts.uv
    weights = part.weights if (part is not None and spec.kind == "skeleton") else None
    targets = dict(part.targets) if (part is not None and spec.kind == "blendshapes") else None
    wrinkles = None
    t0 = time.perf_counter()
    if scene.large.wrinkles:
        attrs = {f"field{i}": f for i, f in enumerate(fields)}
        if weights is not None:
            attrs["weights"] = weights
        for name, d in (targets or {}).items():
            attrs[f"target:{name}"] = d
        V, F, UV, out = refine_mesh(V, F, UV, scene.large.wrinkles, scene.large,
                                    attributes=attrs, wrap_u=ts.wrap_u)
        fields = [out[f"field{i}"] for i in range(len(fields))]
        if weights is not None:
            weights = out["weights"]
        if targets is not None:
            targets = {n: out[f"target:{n}"] for n in targets}
        wrinkles = WrinkleSet(V, F, UV, scene.large.wrinkles, scene.large, wrap_u=ts.wrap_u)
    t["refinement_and_wrinkles"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rig = rig_of(spec, part, V, weights=weights, targets=targets,
                 muscles_on=None if part is None else part.V)
    keys = rig.keyframes(spec)
    updater = FrameUpdater(V, F, UV, ts.wrap_u, fields, r_fine_of(scene), wrinkles)
    t["rig_and_updater"] = time.perf_counter() - t0
    return AnimatedScene(scene=scene, V=V, F=F, UV=UV, wrap_u=ts.wrap_u, fields=fields,
                         heights=heights, wrinkles=wrinkles, rig=rig, keys=keys,
                         updater=updater, part=part, timings=t)
