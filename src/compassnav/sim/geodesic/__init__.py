"""Geodesic distance on the navigable grid: the one place compassnav computes it.

A :class:`DistanceField` answers "how far, through free space, from here to the nearest goal
point" for any number of points of one grid and one goal set: a fast-marching field
(:mod:`.fmm`) guides lookups that are exact on the free-cell polygon (:mod:`.field`, with the
numba kernels of :mod:`.kernels` and the per-grid corner graph of :mod:`.geometry`). Fields
are kept by a :class:`DistanceFieldCache` (:mod:`.cache`), corner graphs by the shared
:class:`GeometryCache` (:func:`geometry_cache`, :func:`clear_geometry_cache`); both are keyed
by content (:mod:`.keys`). The tuning constants live in :mod:`.params`.
"""

from compassnav.sim.geodesic.cache import DistanceFieldCache, geodesic_distance
from compassnav.sim.geodesic.field import DistanceField
from compassnav.sim.geodesic.fmm import march
from compassnav.sim.geodesic.geometry import (
    GeometryCache,
    GridGeometry,
    clear_geometry_cache,
    geometry_cache,
    grid_geometry,
)
from compassnav.sim.geodesic.keys import goal_fingerprint, grid_fingerprint

__all__ = [
    "DistanceField",
    "DistanceFieldCache",
    "GeometryCache",
    "GridGeometry",
    "clear_geometry_cache",
    "geodesic_distance",
    "geometry_cache",
    "goal_fingerprint",
    "grid_fingerprint",
    "grid_geometry",
    "march",
]
