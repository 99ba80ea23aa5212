"""The oracle stop's rule: is the agent at its goal, by the simulator's ground truth?

Stop when within the success distance (:func:`~compassnav.rollout.measures.within_success_distance`)
*and* a goal instance is visible in the frame's instance mask (at least ``min_goal_pixels``
pixels). One definition for the two that apply it: the oracle Stop Agent of evaluation and
serving (:class:`compassnav.policy.stop.OracleStop`) and the labels of GenData's stop
samples (:mod:`compassnav.data.stop_samples`). It lives here, beside the success test,
because ``data/`` may not import ``policy/`` (training reads datasets and must not reach
the policies).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from compassnav.rollout.measures import within_success_distance

MIN_GOAL_PIXELS = 1
"""Oracle stop: a goal instance counts as visible from this many pixels of the mask on."""


def goal_visible(instance: np.ndarray | None, goal_object_ids: Sequence[int], min_goal_pixels: int) -> bool:
    """At least ``min_goal_pixels`` pixels of ``instance`` show one of the goal objects."""
    if instance is None or not goal_object_ids:
        raise ValueError("the oracle stop needs the instance mask and the goal object ids")
    hits = np.isin(instance, np.asarray(goal_object_ids, dtype=instance.dtype))
    return int(np.count_nonzero(hits)) >= int(min_goal_pixels)


def oracle_stops(goal_distance: float, success_distance: float, instance: Callable[[], np.ndarray | None],
                 goal_object_ids: Sequence[int], min_goal_pixels: int = MIN_GOAL_PIXELS) -> bool:
    """The rule. ``instance()`` gives the frame's mask; it is called only within the success
    distance, so a state far from the goal needs none (a simulator may compute it lazily)."""
    return within_success_distance(goal_distance, success_distance) and goal_visible(
        instance(), goal_object_ids, min_goal_pixels)
