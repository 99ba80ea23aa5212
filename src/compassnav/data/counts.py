"""The dataset's headline counts, defined once over *written* samples.

The manifest's totals and ``data stats`` used to count differently (the agent counted
the ambiguous points it recorded for backtracking and the trajectories it kept, stats
counted what is in the shards), so the two disagreed on the same dataset. Both now
count through :class:`Tally`, from the samples that were written, with the ambiguity
thresholds of the run's own configuration:

* a **sample** is one written decision point;
* an **ambiguous point** is a written sample whose decision is ambiguous by
  :func:`~compassnav.data.ambiguity.is_ambiguous` (the same test GenData branches on);
* a **trajectory** is a distinct ``(provenance.unit, provenance.branch)`` among written
  samples. The unit stands for the episode: it is the episode's index in the run, so it
  is unique even where an episodes file repeats an ``episode_id`` (habitat numbers
  episodes per scene), and a trajectory never spans two units, hence never two shards:
  per-unit counts add up to the dataset's;
* a **single-choice** sample offers only action 0, the turn-around
  (``len(candidates) == 1``): a decision with nothing to choose between, reported so
  its share can be judged (and capped by the generator's config).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from compassnav.data.ambiguity import is_ambiguous
from compassnav.data.config import BacktrackConfig
from compassnav.data.schema import RFTSample

SINGLE_CHOICE_CANDIDATES = 1  # only the turn-around (action 0) is offered


@dataclass(frozen=True)
class Thresholds:
    """The ambiguity test's parameters (``BacktrackConfig``'s fields of the same names)."""

    certainty_threshold: float
    distance_tolerance: float

    @classmethod
    def of_config(cls, config: Mapping[str, Any] | None) -> Thresholds:
        """The thresholds a run generated with: its config's ``backtracking`` block (the
        manifest's ``config``), ``BacktrackConfig``'s defaults where absent (a config
        without one, e.g. a hand-made writer config)."""
        bt = (config or {}).get("backtracking") or {}
        fields = BacktrackConfig.model_fields
        return cls(
            float(bt.get("certainty_threshold", fields["certainty_threshold"].default)),
            float(bt.get("distance_tolerance", fields["distance_tolerance"].default)),
        )


def trajectory_key(unit: int, branch: str) -> tuple[int, str]:
    """Which trajectory a sample belongs to (see the module docstring for why the unit)."""
    return int(unit), str(branch)


def is_single_choice(num_candidates: int) -> bool:
    return int(num_candidates) == SINGLE_CHOICE_CANDIDATES


@dataclass
class SampleCounts:
    """The counts the manifest's ``counts`` and ``data stats`` both report."""

    samples: int = 0
    trajectories: int = 0
    ambiguous_points: int = 0
    single_choice: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class Tally:
    """Counts written samples, one :meth:`add` per sample (or per light parquet row)."""

    def __init__(self, thresholds: Thresholds) -> None:
        self.thresholds = thresholds
        self.samples = 0
        self.ambiguous_points = 0
        self.single_choice = 0
        self.steps: dict[tuple[int, str], int] = {}  # trajectory -> its written samples

    def add(self, unit: int, branch: str, distances: Sequence[float | None], certainty: float) -> None:
        """One written sample: its provenance (unit, branch), its candidates' geodesic
        distances in id order (turn-around first, ``None`` = unreachable), its certainty."""
        th = self.thresholds
        self.samples += 1
        self.ambiguous_points += is_ambiguous(distances, float(certainty), th.certainty_threshold, th.distance_tolerance)
        self.single_choice += is_single_choice(len(distances))
        key = trajectory_key(unit, branch)
        self.steps[key] = self.steps.get(key, 0) + 1

    def add_sample(self, s: RFTSample) -> None:
        self.add(s.provenance.unit, s.provenance.branch, [c.distance for c in s.candidates], s.certainty)

    def add_row(self, row: Mapping[str, Any]) -> None:
        """A shard row read with at least the ``candidates``, ``certainty`` and
        ``provenance`` columns (:data:`ROW_COLUMNS`)."""
        prov = row["provenance"]
        self.add(prov["unit"], prov["branch"], [c["distance"] for c in row["candidates"]], row["certainty"])

    def counts(self) -> SampleCounts:
        return SampleCounts(self.samples, len(self.steps), self.ambiguous_points, self.single_choice)


ROW_COLUMNS = ("candidates", "certainty", "provenance")
"""The parquet columns :meth:`Tally.add_row` reads (no image is decoded)."""


def count_samples(samples: Iterable[RFTSample], thresholds: Thresholds) -> SampleCounts:
    tally = Tally(thresholds)
    for s in samples:
        tally.add_sample(s)
    return tally.counts()
