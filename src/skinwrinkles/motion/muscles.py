"""Waters' muscle model of the face (Waters 1987; the paper's Section 4 animates the face with it).

Two kinds of muscle move the skin:

- A **linear** muscle has a head fixed on the skull and a tail (insertion) in
  the skin. A skin point p at distance D from the head, at angle alpha from the
  head -> tail axis, moves towards the head by ``k * A(alpha) * R(D) * c``
  where k in [0, 1] is the activation, c the muscle's largest pull (mm),
  ``A = cos(pi/2 * alpha / omega)`` inside the angular zone of influence
  alpha <= omega (0 outside), and the radial fall-off is
  ``R = sin(pi/2 * D / Rs)`` for D <= Rs (the skin at the bony head does not
  move) and ``R = cos(pi/2 * (D - Rs) / (Rf - Rs))`` for Rs < D <= Rf; Rs is
  the head-to-tail length, so the pull is largest at the insertion.
  (Waters' angular factor is cos(alpha) cut at omega; the form here is zero
  at the zone's edge, so the displacement is continuous there.)
- A **sphincter** muscle (orbicularis oris and oculi) is an ellipse with
  semi-axes a, b in the plane of the face; a point at elliptical radius
  ``rho = sqrt(x^2/a^2 + y^2/b^2) < 1`` moves towards the centre by
  ``k * c * (1 - rho) * (c_centre - p)`` in the plane (c a fraction here).

:func:`default_muscles` places the paper's set on a face from landmarks
(:func:`face_landmarks`: eye and mouth centres, the top of the forehead, the
face's forward axis) that it computes from the part's geometry and groups:
frontalis inner and outer, corrugator, zygomatic major, levator labii (each
left and right), orbicularis oculi left and right, orbicularis oris.
Expressions are activations of them (:data:`skinwrinkles.motion.animation` presets:
surprise and brow raise = frontalis; frown = corrugator; smile = zygomatic
major + orbicularis oculi).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skinwrinkles.core.errors import SceneError

__all__ = ["Muscle", "muscle_displacement", "apply_muscles", "face_landmarks",
           "default_muscles", "MuscleRig", "LANDMARKS", "LANDMARKS_OPTIONAL", "face_frame",
           "LandmarkMuscleRig", "face_landmark_points"]


@dataclass
class Muscle:
    """One muscle of Waters' model.

    Parameters
    ----------
    name : str
        Its name (``frontalis_inner_L``).
    kind : {'linear', 'sphincter'}
        Linear muscles pull toward their head; a sphincter squeezes toward its centre.
    head, tail : (3,) ndarray
        mm. Linear: the bony attachment and the skin insertion. Sphincter:
        ``head`` is the centre, ``tail`` a point giving the direction of the a
        axis (its distance is ignored).
    omega : float
        Degrees, the half-angle of a linear muscle's zone of influence.
    fall : float
        Rf / Rs, how far past the insertion a linear muscle still pulls.
    pull : float
        Linear: largest displacement in mm; sphincter: largest fraction of the
        distance to the centre.
    a, b : float
        Sphincter semi-axes, mm.
    normal : (3,) ndarray, optional
        Sphincter: the normal of its plane (default: from head and tail).
    depth : float
        Sphincter: points farther than this from its plane (mm) are not moved.
    """

    name: str
    kind: str
    head: np.ndarray
    tail: np.ndarray
    omega: float = 35.0
    fall: float = 1.6
    pull: float = 8.0
    a: float = 0.0
    b: float = 0.0
    normal: np.ndarray | None = None
    depth: float = 25.0

    def __post_init__(self) -> None:
        self.head = np.asarray(self.head, dtype=np.float64)
        self.tail = np.asarray(self.tail, dtype=np.float64)
        if self.kind not in ("linear", "sphincter"):
            raise ValueError(f"muscle kind must be 'linear' or 'sphincter', got {self.kind!r}")
        if self.kind == "linear" and np.linalg.norm(self.tail - self.head) == 0:
            raise ValueError(f"muscle {self.name}: head and tail coincide")
        if self.kind == "sphincter" and (self.a <= 0 or self.b <= 0):
            raise ValueError(f"muscle {self.name}: a sphincter needs a > 0 and b > 0")


def muscle_displacement(V: np.ndarray, m: Muscle, activation: float) -> np.ndarray:
    """The displacement that muscle ``m`` at ``activation`` gives points ``V``.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Rest positions, mm.
    m : Muscle
        The muscle.
    activation : float
        Contraction in [0, 1].

    Returns
    -------
    (n, 3) float ndarray
        Displacement, mm (zero outside the muscle's zone).
    """
    V = np.asarray(V, dtype=np.float64)
    out = np.zeros_like(V)
    k = float(activation)
    if k == 0.0:
        return out
    if m.kind == "linear":
        axis = m.tail - m.head
        Rs = np.linalg.norm(axis)
        axis = axis / Rs
        Rf = m.fall * Rs
        P = V - m.head
        D = np.linalg.norm(P, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cosa = np.clip(P @ axis / D, -1.0, 1.0)
        alpha = np.degrees(np.arccos(np.where(D > 0, cosa, 1.0)))
        inside = (D > 0) & (D <= Rf) & (alpha <= m.omega)
        A = np.cos(0.5 * np.pi * alpha[inside] / m.omega)
        d = D[inside]
        R = np.where(d <= Rs, np.sin(0.5 * np.pi * d / Rs),
                     np.cos(0.5 * np.pi * (d - Rs) / max(Rf - Rs, 1e-12)))
        # towards the head, unit direction
        out[inside] = -(k * m.pull * A * R / d)[:, None] * P[inside]
        return out
    # sphincter: an ellipse in the plane through the centre with normal m.normal
    n = np.array([0.0, 0.0, 1.0]) if m.normal is None else np.asarray(m.normal, float)
    n = n / np.linalg.norm(n)
    ex = m.tail - m.head
    ex = ex - (ex @ n) * n
    ex /= np.linalg.norm(ex)
    ey = np.cross(n, ex)
    P = V - m.head
    x, y, z = P @ ex, P @ ey, P @ n
    rho = np.sqrt((x / m.a) ** 2 + (y / m.b) ** 2)
    inside = (rho < 1.0) & (np.abs(z) <= m.depth)
    f = k * m.pull * (1.0 - rho[inside])
    inplane = x[inside, None] * ex + y[inside, None] * ey
    out[inside] = -f[:, None] * inplane
    return out


def apply_muscles(V: np.ndarray, muscles: list[Muscle], activations: dict[str, float]) -> np.ndarray:
    """Rest positions moved by every active muscle (displacements add).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Rest positions, mm.
    muscles : list of Muscle
        The face's muscles.
    activations : dict of str to float
        Muscle name -> contraction in [0, 1]; muscles not named stay relaxed.

    Returns
    -------
    (n, 3) float ndarray
        Moved positions, mm.

    Raises
    ------
    SceneError
        An activation names a muscle not in ``muscles`` (close names are listed).
    """
    by_name = {m.name: m for m in muscles}
    out = np.asarray(V, dtype=np.float64).copy()
    for name, a in activations.items():
        if name not in by_name:
            import difflib
            close = difflib.get_close_matches(name, list(by_name), n=3, cutoff=0.5)
            raise SceneError(f"no muscle named '{name}'", place="animation.keyframes",
                             fix=("close names: " + ", ".join(close)) if close else
                             "muscles: " + ", ".join(by_name))
        out += muscle_displacement(V, by_name[name], a)
    return out


def face_landmarks(V: np.ndarray, groups: dict | None = None, meta: dict | None = None) -> dict:
    """Landmarks of a face for placing muscles, from its geometry.

    Uses the part's ``meta`` eye and mouth centres when it has them, else the
    ``eyes`` and ``mouth`` vertex groups (left/right by the sign of x, +x being
    the face's left as in MakeHuman), else fractions of the bounding box.

    Parameters
    ----------
    V : (n, 3) float ndarray
        The face's rest vertices, mm (y up, z forward).
    groups : dict of str to int ndarray, optional
        Named vertex groups of the part.
    meta : dict, optional
        The part's metadata (``eye_left``, ``eye_right``, ``mouth`` centres,
        optionally ``brow_y``, the height of the brows).

    Returns
    -------
    dict
        ``eye_left``, ``eye_right``, ``mouth`` (3,), ``brow_y`` (height of the
        brows), ``top_y`` (top of the forehead), ``forward`` (3,) unit,
        ``up`` (3,) unit, ``half_ipd`` (mm).
    """
    V = np.asarray(V, dtype=np.float64)
    groups = groups or {}
    meta = meta or {}
    lo, hi = V.min(axis=0), V.max(axis=0)
    size = hi - lo
    if "eye_left" in meta and "eye_right" in meta:
        el, er = np.asarray(meta["eye_left"], float), np.asarray(meta["eye_right"], float)
    elif "eyes" in groups:
        E = V[groups["eyes"]]
        el, er = E[E[:, 0] > E[:, 0].mean()].mean(0), E[E[:, 0] <= E[:, 0].mean()].mean(0)
    else:
        c = lo + size * [0.5, 0.55, 0.8]
        el, er = c + [0.2 * size[0], 0, 0], c - [0.2 * size[0], 0, 0]
    if "mouth" in meta:
        mouth = np.asarray(meta["mouth"], float)
    elif "mouth" in groups:
        mouth = V[groups["mouth"]].mean(0)
    else:
        mouth = lo + size * [0.5, 0.2, 0.9]
    eye_y = 0.5 * (el[1] + er[1])
    half = 0.5 * abs(el[0] - er[0])
    top = V[groups["forehead"], 1].max() if "forehead" in groups else hi[1]
    brow = float(meta["brow_y"]) if "brow_y" in meta else eye_y + 0.55 * half
    return {"eye_left": el, "eye_right": er, "mouth": mouth, "eye_y": eye_y,
            "brow_y": brow, "top_y": float(top),
            "forward": np.array([0.0, 0.0, 1.0]), "up": np.array([0.0, 1.0, 0.0]),
            "half_ipd": half}


def _surface(V: np.ndarray, x: float, y: float, below: float = 0.0) -> np.ndarray:
    """The frontmost skin point near (x, y), pushed ``below`` mm into the head."""
    d2 = (V[:, 0] - x) ** 2 + (V[:, 1] - y) ** 2
    near = np.argsort(d2)[:8]
    z = V[near, 2].max()
    return np.array([x, y, z - below])


def default_muscles(V: np.ndarray, groups: dict | None = None, meta: dict | None = None
                    ) -> list[Muscle]:
    """The paper's facial muscles placed on a face (y up, z forward, +x its left).

    Parameters
    ----------
    V : (n, 3) float ndarray
        The face's rest vertices, mm.
    groups : dict of str to int ndarray, optional
        Named vertex groups (see :func:`face_landmarks`).
    meta : dict, optional
        The part's metadata (see :func:`face_landmarks`).

    Returns
    -------
    list of Muscle
        frontalis_inner_L/R, frontalis_outer_L/R, corrugator_L/R,
        zygomatic_major_L/R, levator_labii_L/R, orbicularis_oculi_L/R,
        orbicularis_oris.
    """
    V = np.asarray(V, dtype=np.float64)
    L = face_landmarks(V, groups, meta)
    e = L["half_ipd"]
    ey, brow, top = L["eye_y"], L["brow_y"], L["top_y"]
    my = L["mouth"][1]
    mx = L["mouth"][0]
    out: list[Muscle] = []
    for side, sx in (("L", 1.0), ("R", -1.0)):
        ex = L["eye_left"][0] if side == "L" else L["eye_right"][0]
        # frontalis: from the scalp (galea, above the forehead) down to the brow skin
        for part, x in (("inner", 0.35 * e), ("outer", 1.15 * e)):
            tail = _surface(V, sx * x, brow)
            head = _surface(V, sx * x, top, below=4.0) + [0, 0.35 * (top - brow), 0]
            out.append(Muscle(f"frontalis_{part}_{side}", "linear", head, tail,
                              omega=40.0, fall=1.35, pull=4.0))
        # corrugator: from the nasal end of the brow ridge out to mid-brow skin
        out.append(Muscle(f"corrugator_{side}", "linear",
                          _surface(V, sx * 0.12 * e, ey + 0.25 * e, below=5.0),
                          _surface(V, sx * 0.75 * e, brow), omega=40.0, fall=1.3, pull=6.0))
        # zygomatic major: from the cheekbone down to the mouth corner
        corner = _surface(V, mx + sx * 0.75 * e, my)
        out.append(Muscle(f"zygomatic_major_{side}", "linear",
                          _surface(V, sx * 1.55 * e, ey - 0.7 * e, below=8.0), corner,
                          omega=30.0, fall=1.3, pull=7.0))
        # levator labii: from below the orbit down to the upper lip
        out.append(Muscle(f"levator_labii_{side}", "linear",
                          _surface(V, sx * 0.55 * e, ey - 0.6 * e, below=5.0),
                          _surface(V, sx * 0.3 * e, my + 0.3 * e), omega=25.0, fall=1.3,
                          pull=4.0))
        # orbicularis oculi: ellipse round the eye
        c = np.array([ex, ey, L["eye_left"][2] if side == "L" else L["eye_right"][2]])
        out.append(Muscle(f"orbicularis_oculi_{side}", "sphincter", c, c + [1.0, 0, 0],
                          a=0.85 * e, b=0.6 * e, pull=0.25, depth=30.0))
    c = np.asarray(L["mouth"], dtype=np.float64)
    out.append(Muscle("orbicularis_oris", "sphincter", c, c + [1.0, 0, 0], a=1.1 * e,
                      b=0.65 * e, pull=0.3, depth=30.0))
    return out


class MuscleRig:
    """The muscles of a face with their names, applied to its rest positions.

    Calling it with a dict of activations gives the (n, 3) moved vertices, mm.

    Parameters
    ----------
    V_rest : (n, 3) float ndarray
        Rest positions, mm.
    muscles : list of Muscle
        The face's muscles.
    """

    def __init__(self, V_rest: np.ndarray, muscles: list[Muscle]) -> None:
        self.V_rest = np.asarray(V_rest, dtype=np.float64)
        self.muscles = list(muscles)
        self.names = [m.name for m in self.muscles]

    @classmethod
    def of_part(cls, part) -> "MuscleRig":
        """The default muscles placed on a bundled face part.

        Parameters
        ----------
        part : parts.BodyPart
            A face (its vertices, groups and meta place the muscles).

        Returns
        -------
        MuscleRig
            Over the part's rest vertices.
        """
        return cls(part.V, default_muscles(part.V, part.groups, getattr(part, "meta", {})))

    def __call__(self, activations: dict[str, float]) -> np.ndarray:
        """Deformed positions (n, 3) for ``activations`` (muscle -> [0, 1])."""
        return apply_muscles(self.V_rest, self.muscles, activations)


#: the landmarks a user gives to place the muscles on any face (3D points)
LANDMARKS = ("eye_left", "eye_right", "mouth_left", "mouth_right")
#: landmarks that may be given too
LANDMARKS_OPTIONAL = ("brow_left", "brow_right")


def face_frame(landmarks: dict, V: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The face's own frame from its landmarks: +x its left, y up, z forward.

    x runs from the right eye to the left; forward is the normal of the skin
    around the eyes and mouth (the least-variance axis of the vertices within
    the eye-to-mouth distance of their centre) when ``V`` is given, else the
    normal of the landmarks' own plane; y completes the frame.

    Parameters
    ----------
    landmarks : dict of str to (3,) array_like
        ``eye_left``, ``eye_right`` (eye centres), ``mouth_left``,
        ``mouth_right`` (the mouth corners), mm; "left" is the face's own left.
    V : (n, 3) float ndarray, optional
        The face's vertices, mm (for the forward axis).

    Returns
    -------
    R : (3, 3) float64 ndarray
        Rows are the face's x (towards its left eye), y (up) and z (forward,
        out of the face) axes in world coordinates.
    origin : (3,) float64 ndarray
        Between the eyes.

    Raises
    ------
    ValueError
        A landmark is missing, or they are collinear.

    Examples
    --------
    >>> R, o = face_frame({"eye_left": [30, 0, 0], "eye_right": [-30, 0, 0],
    ...                    "mouth_left": [20, -60, 0], "mouth_right": [-20, -60, 0]})
    >>> R.round(6).tolist(), o.tolist()
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0, 0.0, 0.0])
    """
    missing = [k for k in LANDMARKS if k not in landmarks]
    if missing:
        raise ValueError(f"landmarks {', '.join(missing)} are missing (give {', '.join(LANDMARKS)})")
    P = {k: np.asarray(landmarks[k], dtype=np.float64).reshape(3) for k in landmarks}
    eyes = 0.5 * (P["eye_left"] + P["eye_right"])
    mouth = 0.5 * (P["mouth_left"] + P["mouth_right"])
    x = P["eye_left"] - P["eye_right"]
    up = eyes - mouth
    if np.linalg.norm(x) < 1e-9 or np.linalg.norm(np.cross(x, up)) < 1e-9 * np.linalg.norm(x) ** 2:
        raise ValueError("the landmarks are collinear: the eyes and the mouth must span the face")
    x = x / np.linalg.norm(x)
    forward = np.cross(x, up)               # right-handed: x left, y up, z forward
    if V is not None:
        # eye centres sit deep in the sockets, so the landmarks' plane leans back; the
        # skin around them says where the face looks
        c = 0.5 * (eyes + mouth)
        near = V[np.linalg.norm(V - c, axis=1) < np.linalg.norm(up)]
        if len(near) >= 3:
            Q = near - near.mean(axis=0)
            n = np.linalg.eigh(Q.T @ Q)[1][:, 0]
            forward = n if n @ forward >= 0 else -n
    z = forward - x * (forward @ x)
    z = z / np.linalg.norm(z)
    return np.stack([x, np.cross(z, x), z]), eyes


class LandmarkMuscleRig:
    """Waters' muscles placed on any face by its landmarks (no bones, no shapes needed).

    The face is turned into its own frame (:func:`face_frame`), the muscles are
    placed there as on the bundled face (:func:`default_muscles`, from the eye
    and mouth centres and the brows), moved, and turned back.

    Parameters
    ----------
    V_rest : (n, 3) float ndarray
        The positions to move (e.g. a refined mesh), mm.
    landmarks : dict of str to (3,) array_like
        See :func:`face_frame`; ``brow_left``/``brow_right`` optional, mm.
    V_place : (k, 3) float ndarray, optional
        The mesh the muscles are placed by (default ``V_rest``).

    Examples
    --------
    >>> from skinwrinkles.mesh.parts import load_part
    >>> face = load_part("face")
    >>> rig = LandmarkMuscleRig(face.V, face_landmark_points(face.V, face.groups, face.meta))
    >>> moved = rig({"frontalis_inner_L": 1.0})
    >>> bool((moved - face.V)[:, 1].max() > 1.0)
    True
    """

    def __init__(self, V_rest: np.ndarray, landmarks: dict, V_place: np.ndarray | None = None
                 ) -> None:
        self.V_rest = np.asarray(V_rest, dtype=np.float64)
        place = self.V_rest if V_place is None else np.asarray(V_place, dtype=np.float64)
        self.R, self.origin = face_frame(landmarks, place)
        canon = self.to_face(place)
        L = {k: self.to_face(np.asarray(v, dtype=np.float64).reshape(1, 3))[0]
             for k, v in landmarks.items()}
        meta = {"eye_left": L["eye_left"], "eye_right": L["eye_right"],
                "mouth": 0.5 * (L["mouth_left"] + L["mouth_right"])}
        if "brow_left" in L and "brow_right" in L:
            meta["brow_y"] = 0.5 * (L["brow_left"][1] + L["brow_right"][1])
        self.muscles = default_muscles(canon, None, meta)
        self.names = [m.name for m in self.muscles]
        self._canon_rest = self.to_face(self.V_rest)

    def to_face(self, V: np.ndarray) -> np.ndarray:
        """World positions in the face's frame.

        Parameters
        ----------
        V : (n, 3) float ndarray
            Positions, mm, world coordinates.

        Returns
        -------
        (n, 3) float64 ndarray
            The same points in the face's frame (origin between the eyes).
        """
        return (np.asarray(V, dtype=np.float64) - self.origin) @ self.R.T

    def __call__(self, activations: dict[str, float]) -> np.ndarray:
        moved = apply_muscles(self._canon_rest, self.muscles, activations)
        return moved @ self.R + self.origin


def face_landmark_points(V: np.ndarray, groups: dict | None = None, meta: dict | None = None
                         ) -> dict:
    """The landmark points of a bundled face, as a user would give them.

    Parameters
    ----------
    V : (n, 3) float ndarray
        The face, mm (y up, z forward).
    groups, meta : dict, optional
        As for :func:`face_landmarks`.

    Returns
    -------
    dict of str to (3,) float64 ndarray
        ``eye_left``, ``eye_right``, ``mouth_left``, ``mouth_right``,
        ``brow_left``, ``brow_right``.
    """
    L = face_landmarks(V, groups, meta)
    h, m = L["half_ipd"], np.asarray(L["mouth"], dtype=np.float64)
    el, er = np.asarray(L["eye_left"], float), np.asarray(L["eye_right"], float)
    return {"eye_left": el, "eye_right": er,
            "mouth_left": m + [0.75 * h, 0, 0], "mouth_right": m - [0.75 * h, 0, 0],
            "brow_left": el + [0, L["brow_y"] - el[1], 0],
            "brow_right": er + [0, L["brow_y"] - er[1], 0]}

