"""One definition of samples, trajectories, ambiguous points and single-choice samples:
the manifest's totals and ``data stats`` count through it and agree on every dataset."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from compassnav.data.counts import SampleCounts, Tally, Thresholds, count_samples
from compassnav.data.stats import compute_stats
from compassnav.data.writer import DatasetWriter, UnitResult, UnitStats, iter_samples, read_manifest
from test_data_fixtures import make_sample

COUNTED = list(SampleCounts().as_dict())
THRESHOLDS = {"backtracking": {"certainty_threshold": 0.1, "distance_tolerance": 0.25}}
SMALL = ["sim.camera.res_factor=12", "split=val", "units_per_shard=2"]
REAL_EPISODES = 4  # enough for branches, ambiguous and single-choice samples at seed 0


def _stats_counts(data_dir: Path) -> dict[str, int]:
    st = compute_stats(data_dir)
    return {k: getattr(st, k) for k in COUNTED}


def _unit(unit: int, samples: list, episode_id: str) -> UnitResult:
    """A unit whose producer-side counts are deliberately wrong: the writer recounts."""
    bogus = UnitStats(unit=unit, episode_id=episode_id, success=True, samples=99, trajectories=99, ambiguous_points=99)
    return UnitResult(unit, samples, bogus)


def test_the_definitions_on_hand_made_samples(tmp_path: Path) -> None:
    tie = [3.0, 2.0, 2.1]  # candidates 1 and 2 within 0.25 m: ambiguous
    clear = [3.0, 2.0, 6.0]  # one clear best at certainty 0.42: not ambiguous
    only_turn = [4.0]  # only the turn-around: single choice, never ambiguous
    unit0 = [make_sample(0, 0, distances=tie), make_sample(0, 1, distances=clear), make_sample(0, 2, distances=only_turn),
             make_sample(0, 3, distances=tie, branch="0.0")]  # a branch: a second trajectory
    # unit 1 repeats unit 0's episode id (habitat numbers episodes per scene): still its own trajectory
    unit1 = [replace(make_sample(1, k, distances=d), episode_id=unit0[0].episode_id) for k, d in enumerate((only_turn, clear))]
    expected = SampleCounts(samples=6, trajectories=3, ambiguous_points=2, single_choice=2)
    th = Thresholds.of_config(THRESHOLDS)
    assert count_samples(unit0 + unit1, th) == expected

    w = DatasetWriter(tmp_path, num_units=2, seed=0, config=THRESHOLDS, units_per_shard=1)
    w.add(_unit(0, unit0, unit0[0].episode_id))
    w.add(_unit(1, unit1, unit0[0].episode_id))
    manifest = w.close()
    assert {k: manifest["counts"][k] for k in COUNTED} == expected.as_dict()
    assert _stats_counts(tmp_path) == expected.as_dict()
    per_unit = [s for sh in manifest["shards"] for s in sh["unit_stats"]]
    assert [u["ambiguous_points"] for u in per_unit] == [2, 0] and [u["trajectories"] for u in per_unit] == [2, 1]


def test_thresholds_come_from_the_runs_config() -> None:
    assert Thresholds.of_config({"backtracking": {"certainty_threshold": 0.5}}) == Thresholds(0.5, Thresholds.of_config(None).distance_tolerance)
    tally = Tally(Thresholds(certainty_threshold=0.5, distance_tolerance=0.0))
    tally.add(0, "0", [3.0, 2.0, 6.0], certainty=0.42)  # below the raised threshold
    assert tally.counts() == SampleCounts(samples=1, trajectories=1, ambiguous_points=1, single_choice=0)


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig
    from compassnav.data.generate import generate_dataset

    out = tmp_path_factory.mktemp("counts") / "rft"
    manifest = generate_dataset(load_config(GenDataConfig, None, SMALL), episodes=REAL_EPISODES, seed=0, out=out)
    return out, manifest


def test_manifest_and_stats_agree_on_a_generated_dataset(generated: tuple[Path, dict]) -> None:
    out, manifest = generated
    counts = {k: manifest["counts"][k] for k in COUNTED}
    assert counts == _stats_counts(out) == {k: read_manifest(out)["counts"][k] for k in COUNTED}
    samples = list(iter_samples(out))
    assert counts["samples"] == len(samples) > 0
    assert counts["trajectories"] == len({(s.provenance.unit, s.provenance.branch) for s in samples}) > REAL_EPISODES - 1
    assert counts["ambiguous_points"] > 0, "no ambiguous point written: the comparison would prove little"
    st = compute_stats(out)
    assert counts["single_choice"] == st.candidates_per_step.get(1, 0)
    assert sum(st.steps_per_trajectory) == counts["samples"] and len(st.steps_per_trajectory) == counts["trajectories"]
