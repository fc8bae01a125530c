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
           "bezier_points", "unique_edges", "clamp_uv", "Pick", "pick",
           "ARROW_SCALE"]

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
        """Texture-space points to screen pixels.

        Parameters
        ----------
        uv : (..., 2) array_like
            Texture-space points.

        Returns
        -------
        (..., 2) float ndarray
            Screen pixels (y down).

        Examples
        --------
        >>> from skinwrinkles.viewer.geometry import PanelRect
        >>> PanelRect(10, 20, 100).to_screen([[0, 0], [1, 1]])
        array([[ 10., 120.],
               [110.,  20.]])
        """
        uv = np.asarray(uv, dtype=np.float64)
        x = self.x0 + uv[..., 0] * self.size
        y = self.y0 + (1.0 - uv[..., 1]) * self.size  # v up, screen y down
        return np.stack([x, y], axis=-1)

    def to_uv(self, xy: np.ndarray) -> np.ndarray:
        """Screen pixels to texture-space points (not clamped).

        Parameters
        ----------
        xy : (..., 2) array_like
            Screen pixels.

        Returns
        -------
        (..., 2) float ndarray
            Texture-space points.

        Examples
        --------
        >>> from skinwrinkles.viewer.geometry import PanelRect
        >>> PanelRect(10, 20, 100).to_uv([60, 70])
        array([0.5, 0.5])
        """
        xy = np.asarray(xy, dtype=np.float64)
        u = (xy[..., 0] - self.x0) / self.size
        v = 1.0 - (xy[..., 1] - self.y0) / self.size
        return np.stack([u, v], axis=-1)

    def contains(self, xy) -> bool:
        """Whether the screen point is inside the panel's square.

        Parameters
        ----------
        xy : (2,) sequence of float
            Screen pixels.

        Returns
        -------
        bool
        """
        u, v = self.to_uv(xy)
        eps = 1e-9  # the panel's own edges count as inside despite rounding
        return bool(-eps <= u <= 1.0 + eps and -eps <= v <= 1.0 + eps)


def clamp_uv(uv) -> list[float]:
    """A texture-space point clamped into [0,1]^2, as a plain list (TOML-ready).

    Parameters
    ----------
    uv : (2,) array_like
        Texture space.

    Returns
    -------
    list of float
        ``[u, v]``.

    Examples
    --------
    >>> from skinwrinkles.viewer.geometry import clamp_uv
    >>> clamp_uv([1.5, -0.25])
    [1.0, 0.0]
    """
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

    Returns
    -------
    int
        Index into ``points``, or -1.

    Examples
    --------
    >>> from skinwrinkles.viewer.geometry import nearest_within
    >>> nearest_within(np.array([[0.0, 0.0], [10.0, 0.0]]), [9.0, 1.0], 3.0)
    1
    >>> nearest_within(np.array([[0.0, 0.0]]), [9.0, 1.0], 3.0)
    -1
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

    Parameters
    ----------
    anchor : (2,) array_like
        The vector's vertex, texture space.
    direction : (2,) array_like
        Its direction, texture space (any length).
    magnitude : float
        Its magnitude, in [0, 1].
    scale : float
        Arrow length of magnitude 1, texture units.

    Returns
    -------
    (2,) float ndarray
        The tip, texture space.

    Examples
    --------
    >>> from skinwrinkles.viewer.geometry import arrow_tip
    >>> arrow_tip([0.5, 0.5], [2.0, 0.0], 0.5, scale=0.1)
    array([0.55, 0.5 ])
    """
    d = np.asarray(direction, dtype=np.float64).reshape(2)
    n = np.linalg.norm(d)
    d = d / n if n > 0 else np.array([1.0, 0.0])
    return np.asarray(anchor, dtype=np.float64).reshape(2) + d * float(magnitude) * scale


def direction_from_tip(anchor, tip, scale: float = ARROW_SCALE) -> tuple[list[float], float]:
    """The direction and magnitude of an arrow from ``anchor`` to ``tip``.

    A tip on the anchor keeps the direction +u with magnitude 0.

    Parameters
    ----------
    anchor, tip : (2,) array_like
        Texture space.
    scale : float
        Arrow length of magnitude 1, texture units (as for :func:`arrow_tip`).

    Returns
    -------
    direction : list of float
        Unit [du, dv].
    magnitude : float
        In [0, 1] (longer arrows are clamped).

    Examples
    --------
    >>> from skinwrinkles.viewer.geometry import direction_from_tip
    >>> d, m = direction_from_tip([0.5, 0.5], [0.5, 0.56])
    >>> d, round(m, 6)
    ([0.0, 1.0], 0.5)
    """
    d = np.asarray(tip, dtype=np.float64).reshape(2) - np.asarray(anchor, dtype=np.float64).reshape(2)
    n = float(np.linalg.norm(d))
    if n == 0.0:
        return [1.0, 0.0], 0.0
    m = min(n / scale, 1.0)
    return [float(d[0] / n), float(d[1] / n)], float(m)


def bezier_points(control, n: int = 32) -> np.ndarray:
    """Points along the cubic Bezier curve with four control points.

    Parameters
    ----------
    control : (4, 2) array_like
        Control points, texture space.
    n : int
        Number of points.

    Returns
    -------
    (n, 2) float ndarray
        From the first control point to the last.

    Examples
    --------
    >>> from skinwrinkles.viewer.geometry import bezier_points
    >>> bezier_points([[0, 0], [1, 0], [2, 0], [3, 0]], n=4)
    array([[0., 0.],
           [1., 0.],
           [2., 0.],
           [3., 0.]])
    """
    c = np.asarray(control, dtype=np.float64).reshape(4, 2)
    t = np.linspace(0.0, 1.0, n)[:, None]
    s = 1.0 - t
    return (s ** 3) * c[0] + 3 * (s ** 2) * t * c[1] + 3 * s * (t ** 2) * c[2] + (t ** 3) * c[3]


def unique_edges(F: np.ndarray) -> np.ndarray:
    """Undirected edges of the triangles, each once, sorted.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (e, 2) int ndarray
        Vertex pairs, smaller id first, rows sorted.

    Examples
    --------
    >>> from skinwrinkles.viewer.geometry import unique_edges
    >>> unique_edges(np.array([[0, 1, 2], [2, 1, 3]])).tolist()
    [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]
    """
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


class Pick:
    """What a click in the panel hit: ``kind`` and indices.

    Parameters
    ----------
    kind : {'none', 'control', 'tip', 'anchor'}
        A wrinkle's control point, a direction vector's tip or anchor, or nothing.
    i : int
        Wrinkle (``control``) or field (``tip``, ``anchor``) index; -1 for none.
    j : int
        Control point or vector index; -1 for none.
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
