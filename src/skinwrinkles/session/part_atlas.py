"""A bundled body part atlased with xatlas (``mapping.method = "atlas"`` on ``part.bundled``).

A closed bundled part (``hand_arm``, ``head``) has no one-to-one planar or
cylindrical map. As for a mesh file (:func:`skinwrinkles.session.stages.load_body`),
``mapping.method = "atlas"`` cuts it into xatlas charts
(:func:`skinwrinkles.texture.atlas.atlas_map`) and splits it at their seams;
here the part's per-vertex data follow the split: skin weights, shape targets,
base ids and vertex groups (a group holds every copy of its vertices), and
``weld`` gives the welded vertex of each copy, so that the rig moves the copies
of a seam vertex as one and the displaced mesh is made one again at the seams.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from skinwrinkles.mesh.geometry import split_at_seams
from skinwrinkles.mesh.parts import BodyPart
from skinwrinkles.texture.atlas import atlas_map

__all__ = ["atlas_part"]

log = logging.getLogger(__name__)


def atlas_part(part: BodyPart, size: int) -> BodyPart:
    """The part split at the seams of an xatlas atlas, with its UVs and per-vertex data.

    Parameters
    ----------
    part : BodyPart
        A bundled part (closed or not; its own UVs, if any, are replaced).
    size : int
        Side of the image the atlas is packed for, texels (the scene's ``fine.size``).

    Returns
    -------
    BodyPart
        A copy whose V, F, UV are the split mesh (one UV per vertex), ``weights``,
        ``targets`` and ``base_ids`` indexed by it, ``groups`` holding every copy, and
        ``weld`` the vertex of the part's welded surface of each copy.

    Raises
    ------
    MappingError
        xatlas could not pack the charts at that size.
    """
    V = np.asarray(part.V, dtype=np.float64)
    F = np.asarray(part.F, dtype=np.int64)
    base = np.arange(len(V)) if part.weld is None else np.asarray(part.weld, dtype=np.int64)
    UVa, FUVa, rep = atlas_map(V, F, size=int(size), padding=2)
    log.info("atlas of bundled part '%s': %s", part.name, rep.summary())
    Fs, vertex_of, uv_of = split_at_seams(F, FUVa)
    vertex_of = np.asarray(vertex_of, dtype=np.int64)

    def rows(a):
        a = np.asarray(a)
        return a[vertex_of] if a.ndim and len(a) == len(V) else a

    groups = {k: np.flatnonzero(np.isin(vertex_of, np.asarray(g, dtype=np.int64)))
              for k, g in part.groups.items()}
    return dataclasses.replace(
        part, V=V[vertex_of], F=np.asarray(Fs, dtype=np.int64), UV=np.asarray(UVa)[uv_of],
        weights=rows(part.weights), targets={k: rows(d) for k, d in part.targets.items()},
        groups=groups, base_ids=rows(part.base_ids), weld=base[vertex_of])
