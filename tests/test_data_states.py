"""Every recorded state once (issue 8, item 6): backtracking branches that rejoin a recorded
state stop there, a trajectory that loops back records nothing twice, and single-choice
samples are counted and can be capped."""

from __future__ import annotations

import hashlib
from collections import Counter

import pytest

from compassnav.config import load_config
from compassnav.data.config import GenDataConfig
from compassnav.data.parallel import UnitRunner

SMALL = ["sim.camera.width=160", "sim.camera.height=120", "split=val", "episodes_per_scene=2"]
UNITS = 12  # the outside check found 35 of 203 samples repeating a state in a 12-episode set


@pytest.fixture(scope="module")
def results():
    r = UnitRunner(load_config(GenDataConfig, None, SMALL), seed=0)
    try:
        yield [r.run(u) for u in range(UNITS)]
    finally:
        r.close()


def test_no_state_is_recorded_twice(results) -> None:
    samples = [s for res in results for s in res.samples]
    assert all(res.stats.error is None for res in results) and len(samples) > 50
    states = Counter((s.episode_id, tuple(round(v, 4) for v in s.pose)) for s in samples)
    assert states.most_common(1)[0][1] == 1
    images = Counter(hashlib.sha256(s.image).hexdigest() for s in samples)
    assert images.most_common(1)[0][1] == 1


def test_rejoining_branches_are_counted_and_inherit_success(results) -> None:
    rejoined = sum(res.stats.filtered.get("rejoined_branch", 0) for res in results)
    branches = sum(res.stats.branches_run for res in results)
    assert branches > 0 and 0 < rejoined <= branches
    for res in results:  # a rejoined branch succeeds exactly when the trajectory it joined did
        if res.stats.filtered.get("rejoined_branch") and res.stats.success:
            assert res.stats.branches_succeeded >= res.stats.filtered["rejoined_branch"]


ONLY_TURN = SMALL + ["rollout.apm.fallback_arrows=false"]  # no default arrows: single-choice views remain


def test_single_choice_samples_are_counted_and_capped() -> None:
    def run(overrides):
        r = UnitRunner(load_config(GenDataConfig, None, overrides), seed=0)
        try:
            return [r.run(u) for u in range(UNITS)]
        finally:
            r.close()

    single = sum(sum(len(s.candidates) == 1 for s in res.samples) for res in run(ONLY_TURN))
    assert single > 0  # (the writer counts them into the manifest: tests/test_data_counts.py)
    capped = run(ONLY_TURN + ["max_single_choice_samples=0"])
    assert all(len(s.candidates) > 1 for res in capped for s in res.samples)
    assert sum(res.stats.filtered.get("single_choice_cap", 0) for res in capped) > 0
