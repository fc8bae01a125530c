"""The viewer's animation clock: the scene's ``[animation]`` as positions ``V(t)``.

Built from the animation engineer's pieces (:mod:`skinwrinkles.motion.animation`
keyframes and sampling, :mod:`skinwrinkles.motion.skeleton` linear blend skinning,
blend-shape deltas, :mod:`skinwrinkles.motion.muscles` when present) over the mesh
the viewer draws, which may be refined: the skin weights and shape deltas
come from the refinement's interpolated attributes, so refined vertices move
with their neighbours.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

__all__ = ["Animator", "make_animator"]


class Animator:
    """``V(t)``: the deformed, undisplaced positions (n, 3) at time ``t`` seconds.

    Attributes
    ----------
    duration : float
        Seconds from the first keyframe to the last.
    """

    def __init__(self, pose: Callable[[Any], np.ndarray], keys: list, spec) -> None:
        from skinwrinkles.motion.animation import sample
        self._pose, self.keys, self.spec = pose, keys, spec
        self._sample = sample
        self.duration = float(max(keys[-1].time - keys[0].time, 0.0)) if keys else 0.0

    def __call__(self, t: float) -> np.ndarray:
        key = self._sample(self.keys, float(t), self.spec.interpolation, loop=bool(self.spec.loop))
        return self._pose(key)


def make_animator(scene, body, V_rest: np.ndarray, attributes: dict[str, np.ndarray]) -> Animator | None:
    """The animator of ``scene`` over the mesh drawn (``V_rest``), or None if it cannot move.

    The rig is :func:`skinwrinkles.motion.animation.rig_of` (bones, Waters muscles or
    blend shapes) on the mesh drawn, with the refined skin weights and shape
    deltas from ``attributes`` (``"weights"``, ``"target:<name>"``) when the
    mesh was refined. Raises SceneError (from the animation module) for an
    animation naming a bone, muscle or shape the part lacks, or a kind the
    part cannot do.
    """
    from skinwrinkles.motion.animation import rig_of
    spec = scene.animation
    if spec.kind == "none":
        return None
    part = getattr(body, "part", None)
    V_rest = np.asarray(V_rest, dtype=np.float64)
    n = len(V_rest)
    W = attributes.get("weights")
    targets = {name[len("target:"):]: d for name, d in attributes.items()
               if name.startswith("target:") and len(d) == n} or None
    if part is not None and len(part.V) != n:  # refined: only carried attributes fit
        if spec.kind == "skeleton" and (W is None or len(W) != n):
            return None
        if spec.kind == "blendshapes" and targets is None:
            return None
    rig = rig_of(spec, part, V_rest, weights=W if spec.kind == "skeleton" else None,
                 targets=targets if spec.kind == "blendshapes" else None,
                 muscles_on=None if part is None else part.V)
    return Animator(rig, rig.keyframes(spec), spec)
