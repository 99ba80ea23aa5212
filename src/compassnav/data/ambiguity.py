"""Ambiguous decision points (paper App. C.2), the one definition GenData and stats share.

A decision point is ambiguous where "multiple actions have nearly equal A* distances, or
... the decision certainty is below a threshold": GenData records such a state to come
back to and take the alternative, and the dataset statistics report their share. Both
must count the same points, so both read this function with the thresholds recorded in
the run's configuration (``BacktrackConfig``). Counting them over a dataset's written
samples (the manifest's ``ambiguous_points`` and ``data stats``) goes through
:mod:`compassnav.data.counts`, which applies this test.
"""

from __future__ import annotations

from collections.abc import Sequence


def is_ambiguous(
    distances: Sequence[float | None], g: float, certainty_threshold: float, tolerance: float
) -> bool:
    """Whether a decision point is ambiguous.

    ``distances`` are the candidates' geodesic distances (``None`` = unreachable), ``g``
    the decision certainty. With fewer than two reachable candidates there is no
    alternative to branch to, so the point is never ambiguous. Otherwise it is when
    ``g < certainty_threshold`` or at least two candidates lie within ``tolerance``
    metres of the best.
    """
    feasible = sorted(d for d in distances if d is not None)
    if len(feasible) < 2:
        return False
    near = sum(1 for d in feasible if d <= feasible[0] + tolerance)
    return g < certainty_threshold or near >= 2
