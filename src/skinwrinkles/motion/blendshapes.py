"""Blend shapes: a face moved by weighted shape deltas (what today's face rigs use).

``V = V_rest + sum_i w_i * delta_i``. The bundled MakeHuman face carries its
expression units (``eyebrows-left-up``, ``mouth-corner-puller``, ...) as
``part.targets``; the ICT-FaceKit face has its own shapes (``browInnerUp_L``,
...), read through :mod:`skinwrinkles.mesh.ict` from the kit's folder or from the
bundled forehead extract (the kit's MIT notice travels with it).
"""

from __future__ import annotations

import difflib

import numpy as np

from skinwrinkles.core.errors import SceneError

__all__ = ["apply_shapes", "check_shapes"]


def check_shapes(targets: dict, weights: dict, place: str = "animation") -> None:
    """Raise SceneError for a weight naming a shape that ``targets`` lacks (close names listed).

    Parameters
    ----------
    targets : dict of str to (n, 3) ndarray
        The blend shapes there are.
    weights : dict of str to float
        Shape -> weight, as a keyframe gives them.
    place : str
        Where in the scene the weights are, for the message.
    """
    for name in weights:
        if name not in targets:
            close = difflib.get_close_matches(name, list(targets), n=3, cutoff=0.5)
            hint = ("close names: " + ", ".join(close)) if close else \
                ("shapes: " + ", ".join(sorted(targets)[:12]) + (" ..." if len(targets) > 12 else ""))
            raise SceneError(f"no blend shape named '{name}'", place=place, fix=hint)


def apply_shapes(V_rest: np.ndarray, targets: dict[str, np.ndarray],
                 weights: dict[str, float]) -> np.ndarray:
    """Rest positions plus the weighted shape deltas.

    Parameters
    ----------
    V_rest : (n, 3) ndarray
    targets : dict of str to (n, 3) ndarray
        Deltas from the rest positions, mm.
    weights : dict of str to float
        Shape -> weight (0 = rest, 1 = the full shape; other values extrapolate).

    Returns
    -------
    (n, 3) ndarray

    Raises
    ------
    SceneError
        A weight names a shape that is not in ``targets``.

    Examples
    --------
    >>> from skinwrinkles.motion.blendshapes import apply_shapes
    >>> V = np.zeros((2, 3))
    >>> apply_shapes(V, {"up": np.array([[0, 0, 1.0], [0, 0, 2.0]])}, {"up": 0.5})
    array([[0. , 0. , 0.5],
           [0. , 0. , 1. ]])
    """
    check_shapes(targets, weights)
    out = np.asarray(V_rest, dtype=np.float64).copy()
    for name, w in weights.items():
        if w != 0.0:
            d = np.asarray(targets[name], dtype=np.float64)
            if d.shape != out.shape:
                raise ValueError(f"shape '{name}' is {d.shape}, the mesh {out.shape}")
            out += float(w) * d
    return out

