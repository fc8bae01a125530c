"""Pure geometry of the viewer's texture-space panel: transforms and hit-testing.

The panel shows the unit square of texture space (v up) in a square of screen
pixels (y down). Everything the panel needs to decide what a click or a drag
touches lives here, as plain functions of numpy arrays, so it is tested without
a window: mapping between texture space and panel pixels, the nearest point
within a pick radius, the tip of a direction vector's arrow, and the points of
a cubic Bezier curve for drawing.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PanelRect", "nearest_within", "arrow_tip", "direction_from_tip",
           "bezier_points", "unique_edges", "clamp_uv", "Pick", "pick"]

# an arrow of magnitude 1 is this long in texture space
ARROW_SCALE = 0.12


class PanelRect:
    """A square of screen pixels showing texture space [0,1]^2 (v up).

    Parameters
    ----------
    x0, y0 : float
        Screen position of the panel's top-left corner (pixels, y down).
    size : float
        Side of the square in pixels.
    """

    def __init__(self, x0: float, y0: float, size: float) -> None:
        self.x0, self.y0, self.size = float(x0), float(y0), float(size)

    def to_screen(self, uv: np.ndarray) -> np.ndarray:
        """(..., 2) texture-space points -> (..., 2) screen pixels."""
        uv = np.asarray(uv, dtype=np.float64)
        x = self.x0 + uv[..., 0] * self.size
        y = self.y0 + (1.0 - uv[..., 1]) * self.size  # v up, screen y down
        return np.stack([x, y], axis=-1)

    def to_uv(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) screen pixels -> (..., 2) texture-space points (not clamped)."""
        xy = np.asarray(xy, dtype=np.float64)
        u = (xy[..., 0] - self.x0) / self.size
        v = 1.0 - (xy[..., 1] - self.y0) / self.size
        return np.stack([u, v], axis=-1)

    def contains(self, xy) -> bool:
        """Whether the screen point is inside the panel's square."""
        u, v = self.to_uv(xy)
        eps = 1e-9  # the panel's own edges count as inside despite rounding
        return bool(-eps <= u <= 1.0 + eps and -eps <= v <= 1.0 + eps)


def clamp_uv(uv) -> list[float]:
    """A texture-space point clamped into [0,1]^2, as a plain list (TOML-ready)."""
    uv = np.clip(np.asarray(uv, dtype=np.float64).reshape(2), 0.0, 1.0)
    return [float(uv[0]), float(uv[1])]


def nearest_within(points: np.ndarray, query, radius: float) -> int:
    """Index of the point nearest ``query`` if it is within ``radius``, else -1.

    Parameters
    ----------
    points : (k, 2) array
        Candidate points (any common coordinates, e.g. screen pixels).
    query : (2,) array
        The clicked point.
    radius : float
        Pick radius, same units.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return -1
    d2 = np.sum((pts - np.asarray(query, dtype=np.float64).reshape(1, 2)) ** 2, axis=1)
    i = int(np.argmin(d2))
    return i if d2[i] <= radius * radius else -1


def arrow_tip(anchor, direction, magnitude: float, scale: float = ARROW_SCALE) -> np.ndarray:
    """Texture-space tip of a direction vector's arrow drawn from ``anchor``.

    The direction is normalised; the arrow's length is ``magnitude * scale``,
    so dragging the tip sets both direction and magnitude
    (:func:`direction_from_tip` is the inverse).
    """
    d = np.asarray(direction, dtype=np.float64).reshape(2)
    n = np.linalg.norm(d)
    d = d / n if n > 0 else np.array([1.0, 0.0])
    return np.asarray(anchor, dtype=np.float64).reshape(2) + d * float(magnitude) * scale


def direction_from_tip(anchor, tip, scale: float = ARROW_SCALE) -> tuple[list[float], float]:
    """(unit direction, magnitude in [0,1]) of an arrow from ``anchor`` to ``tip``.

    A tip on the anchor keeps the direction +u with magnitude 0.
    """
    d = np.asarray(tip, dtype=np.float64).reshape(2) - np.asarray(anchor, dtype=np.float64).reshape(2)
    n = float(np.linalg.norm(d))
    if n == 0.0:
        return [1.0, 0.0], 0.0
    m = min(n / scale, 1.0)
    return [float(d[0] / n), float(d[1] / n)], float(m)


def bezier_points(control, n: int = 32) -> np.ndarray:
    """(n, 2) points of the cubic Bezier curve with four control points."""
    c = np.asarray(control, dtype=np.float64).reshape(4, 2)
    t = np.linspace(0.0, 1.0, n)[:, None]
    s = 1.0 - t
    return (s ** 3) * c[0] + 3 * (s ** 2) * t * c[1] + 3 * s * (t ** 2) * c[2] + (t ** 3) * c[3]


def unique_edges(F: np.ndarray) -> np.ndarray:
    """(e, 2) undirected edges of the triangles F (m, 3), each once, sorted."""
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


class Pick:
    """What a click in the panel hit: ``kind`` and indices.

    kind is "control" (wrinkle ``i``, control point ``j``), "tip" or "anchor"
    (field ``i``, vector ``j``), or "none".
    """

    def __init__(self, kind: str = "none", i: int = -1, j: int = -1) -> None:
        self.kind, self.i, self.j = kind, i, j

    def __eq__(self, other) -> bool:
        return isinstance(other, Pick) and (self.kind, self.i, self.j) == (other.kind, other.i, other.j)

    def __repr__(self) -> str:
        return f"Pick({self.kind!r}, {self.i}, {self.j})"


def pick(rect: PanelRect, xy, controls: list, vectors: list, radius: float = 6.0) -> Pick:
    """What a click at screen point ``xy`` hits in the texture-space panel.

    Parameters
    ----------
    rect : PanelRect
        The panel.
    xy : (2,)
        The click, screen pixels.
    controls : list of (4, 2) arrays
        Each large wrinkle's control points (texture space).
    vectors : list of lists of (anchor (2,), tip (2,))
        Per field, each direction vector's anchor and arrow tip (texture space).
    radius : float
        Pick radius in pixels.

    Returns
    -------
    Pick
        The nearest item within ``radius``; control points first, then arrow
        tips (so a short arrow can still be turned), then anchors.
    """
    best = (np.inf, Pick())
    xy = np.asarray(xy, dtype=np.float64)
    cands = []
    for i, c in enumerate(controls):
        for j, p in enumerate(np.asarray(c, dtype=np.float64).reshape(-1, 2)):
            cands.append((0, p, Pick("control", i, j)))
    for i, vs in enumerate(vectors):
        for j, (a, t) in enumerate(vs):
            cands.append((1, np.asarray(t, np.float64), Pick("tip", i, j)))
            cands.append((2, np.asarray(a, np.float64), Pick("anchor", i, j)))
    for prio, p, what in cands:
        d = float(np.linalg.norm(rect.to_screen(p) - xy))
        if d <= radius:
            key = prio * 1e6 + d  # priority first, then distance
            if key < best[0]:
                best = (key, what)
    return best[1]
