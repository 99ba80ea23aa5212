"""What one unit (episode) produced, and the run's totals over its units.

Kept apart from the writer so the producers (GenData, distillation) and the writer share
one definition. A unit either produced its samples, was *skipped* for a declared,
deterministic reason (``skipped``: rerunning gives the same answer) or *failed* for a
transient one (``error``: ``--resume`` runs it again). Only units that did neither count
towards the rollout SR / SPL.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from compassnav.data.counts import SampleCounts
from compassnav.data.schema import RFTSample
from compassnav.rollout.measures import mean_measures

if TYPE_CHECKING:
    from compassnav.data.stop_samples import StopSample

STOP_COUNTS = ("stop_positives", "stop_negatives", "stop_dropped_negatives")


@dataclass
class UnitStats:
    """What one unit (episode) produced, kept in the manifest so resume keeps the counts.

    ``samples``, ``trajectories``, ``ambiguous_points`` and ``single_choice`` are counts of
    the unit's *written* samples as :mod:`compassnav.data.counts` defines them: the writer
    fills them in from the samples (whatever the producer set), so the manifest and
    ``data stats`` count the same things.
    """

    unit: int
    episode_id: str = ""
    category: str = ""
    success: bool = False  # the root rollout (oracle-greedy or teacher, oracle's stop) succeeded
    spl: float = 0.0  # its SPL (compassnav.rollout.measures)
    primitive_steps: int = 0
    samples: int = 0
    trajectories: int = 0  # distinct branches among the written samples, root included
    branches_run: int = 0
    branches_succeeded: int = 0
    ambiguous_points: int = 0  # written samples whose decision is ambiguous
    single_choice: int = 0  # written samples offering only the turn-around
    filtered: dict[str, int] = field(default_factory=dict)
    # stop samples (data.stop_samples): positives and negatives written, negatives dropped by balancing
    stop_positives: int = 0
    stop_negatives: int = 0
    stop_dropped_negatives: int = 0
    error: str | None = None  # a unit that failed (transient: retried by --resume, run not complete)
    skipped: str | None = None  # an expected, deterministic skip (parallel.UnitSkipped), with its reason


@dataclass
class UnitResult:
    unit: int
    samples: list[RFTSample]
    stats: UnitStats
    stop_samples: list[StopSample] = field(default_factory=list)  # the Stop Agent's, balanced
    models: tuple[str, ...] = ()  # catalog models the episode's scene shows (sim.assets.credits)


def aggregate(stats: list[dict[str, Any]]) -> tuple[dict[str, Any], dict[str, int]]:
    ok = [s for s in stats if s.get("error") is None and s.get("skipped") is None]
    filters: dict[str, int] = {}
    for s in stats:
        for k, v in s.get("filtered", {}).items():
            filters[k] = filters.get(k, 0) + int(v)
    rollout = mean_measures(ok, ("success", "spl"))
    counts = {
        "units": len(stats),
        "units_failed": sum(s.get("error") is not None for s in stats),
        "units_skipped": sum(s.get("error") is None and s.get("skipped") is not None for s in stats),
        # the written-sample counts (counts.py): a trajectory never spans two units, so
        # the per-unit counts add up to the dataset's
        **{k: sum(int(s.get(k, 0)) for s in stats) for k in SampleCounts().as_dict()},
        **{k: sum(int(s.get(k, 0)) for s in stats) for k in STOP_COUNTS},
        "branches_run": sum(s["branches_run"] for s in ok),
        "branches_succeeded": sum(s["branches_succeeded"] for s in ok),
        "primitive_steps": sum(s["primitive_steps"] for s in ok),
        # SR / SPL of the rollouts that made the data (oracle-greedy or teacher choices with
        # the oracle's automatic stop): a data-quality figure, not a navigation benchmark's SR
        "rollout_sr": rollout["success"],
        "rollout_spl": rollout["spl"],
    }
    return counts, filters
