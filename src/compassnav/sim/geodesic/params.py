"""The tuning constants of the geodesic distance fields, in one place.

Each is a property of the algorithm (cell units), not of a paper setting, so they are
module constants rather than config fields; the measurements behind them are
``benchmarks/bench_geodesic.py`` and ``benchmarks/bench_oracle.py`` (benchmarks/README.md).
"""

from __future__ import annotations

FMM_ORDER = 2
"""scikit-fmm's second-order scheme (bench_geodesic: 0.9% mean error at 5 cm vs 6% for Dijkstra)."""

SEED_RADIUS_CELLS = 1.0
"""Radius, in cells, of the zero level set drawn around each goal point (the seed circle of
:mod:`.fmm`). It must exceed sqrt(2)/2 so the goal's own cell centre is inside (phi < 0)."""

SEED_BAND_CELLS = 3
"""Half-width, in cells, of the neighbourhood around each goal where phi is computed exactly;
fmm reads phi only next to sign changes, so a few cells beyond the seed radius suffice."""

SNAP_NEIGHBOURHOOD_CELLS = 1
"""A query point in a blocked cell snaps to the best free cell within this many cells (a landing
point that grazes the eroded obstacle margin); farther away it is unreachable (inf)."""

NEAR_GOAL_CELLS = 2.0
"""Within this many cells of a goal point a lookup also takes the straight-line distance to it:
bilinear interpolation cannot reproduce the cone tip of |x - goal| (it reads ~half a cell at the
goal itself), and so close to a goal the straight segment is the shortest path."""

DEFAULT_CACHE_SIZE = 32
"""Fields kept by :class:`DistanceFieldCache`; a 500x500 float64 field is 2 MB."""

GUIDE_REL_MARGIN = 0.005
"""Relative part of the half-width of the band of anchor keys tested around the fmm value.
Measured on 12 houses x 2,500 points: the fmm value is off the exact distance by at most 1.7
cells (-0.8 to +1.7), whatever the path length, so the band is mostly absolute; this term only
guards longer paths on bigger floors. Every anchor key below the band is a visibility test
saved, and that is most of the lookup time."""

GUIDE_ABS_MARGIN_CELLS = 2.5
"""Absolute part of that half-width, in cells: ~1.5 x the largest fmm error measured (1.7
cells, where bilinear reads overshoot the cone tips of goals and corners)."""

VISIBILITY_TOLERANCE_CELLS = 1e-6
"""A segment within this many cells of a grid line counts as running along it (both squares
beside it may cover it): corners and goals sit exactly on cell centres, so paths graze corners
and run along walls. Same role and size as ``VISIBILITY_TOLERANCE_M`` of the exact reference
(tests/geodesic_reference.py; 1e-7 m = 2e-6 cells at 5 cm)."""

PRECHECK_SPACING_CELLS = 3.0
"""Before walking every square a segment crosses, visibility tests points along it at halving
spacing down to this many cells: after erosion by the agent radius walls and furniture are
several cells thick, so a blocked segment is usually rejected after a few point tests."""

GEOMETRY_CACHE_SIZE = 8
"""Grids whose corner visibility graph is kept (keyed by content): data generation visits a
scene's episodes together, so a handful covers the scenes in flight."""
