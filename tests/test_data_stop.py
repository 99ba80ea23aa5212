"""Stop samples: GenData records the Stop Agent's question exactly as the Navigator asks it,
labelled by the oracle stop, balanced and counted in the manifest, in shards of their own
that leave the RFT shards byte for byte unchanged."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from compassnav.config import load_config
from compassnav.data.config import GenDataConfig
from compassnav.data.generate import generate_dataset
from compassnav.data.manifest import (
    DatasetError,
    iter_samples,
    iter_stop_samples,
    read_manifest,
    verify_shards,
)
from compassnav.data.parallel import UnitRunner
from compassnav.data.schema import Provenance
from compassnav.data.stop_samples import StopSample, balance, row_to_stop, stop_to_row
from compassnav.decision.actions import turn_around_candidate
from compassnav.decision.model_input import stop_model_input
from compassnav.policy.history import History, HistoryConfig
from compassnav.policy.navigator import Navigator
from compassnav.policy.rules import EpisodeRules
from compassnav.policy.stop import OracleStop, StopAnswer, StopInput
from compassnav.sim.types import Pose

SMALL = ["sim.camera.res_factor=12", "split=val", "units_per_shard=2"]


def _rgb(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


class Asked:
    """A Stop Agent that keeps the question it was asked (the input is what is tested)."""

    name = "asked"
    is_model = False

    def __init__(self) -> None:
        self.inputs: list[StopInput] = []

    def ask(self, inp: StopInput) -> StopAnswer:
        self.inputs.append(inp)
        return StopAnswer("<answer>0</answer>", False)

    def close(self) -> None:
        pass


class Policy0:
    name = "zero"

    def begin_episode(self, episode_id: str) -> None:
        pass

    def act(self, inp):
        from compassnav.policy.base import PolicyOutput

        return PolicyOutput("<answer>0</answer>", 0)

    def close(self) -> None:
        pass


@pytest.mark.parametrize("task", ["objectnav", "iin"])
def test_a_stop_sample_is_what_the_navigator_asks_the_stop_agent(task: str) -> None:
    cfg = load_config(GenDataConfig, None, [*SMALL, "image_format=png", "backtracking.enabled=false", f"task={task}"])
    runner = UnitRunner(cfg, seed=0)
    try:
        stops = []
        for unit in range(4):
            stops = runner.run(unit).stop_samples
            if any(s.label == 1 for s in stops) and any(s.label == 0 for s in stops):
                break
        assert {s.label for s in stops} == {0, 1}, "no unit of four gave a positive and a negative"
        ep = runner.episode(unit)
        sim = runner.sim
        sim.load_scene(ep.scene_id)
        for s in stops:
            pose = Pose(*s.pose)
            obs = sim.render_at(pose)
            goal_rgb = _rgb(s.goal_image) if s.goal_image is not None else None
            agent = Asked()
            nav = Navigator(Policy0(), agent, EpisodeRules(), History(HistoryConfig()), sim.camera, ep.task,
                            ep.goal_category, goal_rgb=goal_rgb)
            nav.decide(obs.rgb, pose, [turn_around_candidate(pose)])
            nav.close()
            asked = agent.inputs[0]
            assert (asked.prompt.system, asked.prompt.user) == (s.system_prompt, s.user_prompt)
            assert "<answer>" in s.system_prompt + s.user_prompt and "STOP" in s.system_prompt + s.user_prompt
            assert np.array_equal(asked.image, _rgb(s.image))  # the raw view (PNG: the very pixels)
            assert np.array_equal(stop_model_input(obs.rgb, ep.task, ep.goal_category, goal_rgb).image, asked.image)
            if task == "iin":
                assert asked.image.shape[1] > sim.camera.intrinsics.width  # view | goal composite
            # the label is the oracle stop's answer on that state
            truth = StopInput(asked.image, asked.prompt, goal_rgb, s.goal_distance, sim.success_distance,
                              obs.instance, tuple(ep.goal_object_ids))
            assert OracleStop().ask(truth).stop == (s.label == 1), s.sample_id
    finally:
        runner.close()


def _stop(label: int, i: int) -> StopSample:
    png = io.BytesIO()
    Image.new("RGB", (4, 4)).save(png, format="PNG")
    return StopSample(f"e/0/{i:03d}", "e", "s", i, "objectnav", "chair", png.getvalue(), label, 1.0 + i, "sys", "user",
                      "v", Provenance("0", None, None, "g", 0, 3))


def test_balance_keeps_every_positive_and_a_seeded_share_of_negatives() -> None:
    samples = [_stop(int(i in (3, 9)), i) for i in range(12)]  # 2 positives, 10 negatives
    one = balance(samples, 1.0, seed=5, unit=3)
    assert (one.positives, one.negatives, one.dropped_negatives) == (2, 2, 8)
    assert [s.step for s in one.samples if s.label == 1] == [3, 9]
    assert [s.step for s in one.samples] == sorted(s.step for s in one.samples)  # original order
    assert [s.step for s in balance(samples, 1.0, seed=5, unit=3).samples] == [s.step for s in one.samples]
    others = {tuple(s.step for s in balance(samples, 1.0, seed=k, unit=3).samples) for k in range(8)}
    assert len(others) > 1  # the seed draws which negatives
    assert balance(samples, 2.5, 5, 3).negatives == 5 and balance(samples, 100.0, 5, 3).negatives == 10
    assert len(balance(samples, None, 5, 3).samples) == 12
    assert balance([s for s in samples if s.label == 0], 1.0, 5, 3).samples == []  # no positive: no negative


def test_a_stop_row_round_trips() -> None:
    s = _stop(1, 4)
    assert row_to_stop(stop_to_row(s)) == s
    assert s.answer == "<answer>1</answer>"


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("stopdata")
    out = {}
    for name, extra in (("on", []), ("off", ["stop_samples.enabled=false"]), ("ratio2", ["stop_samples.negatives_per_positive=2"])):
        cfg = load_config(GenDataConfig, None, [*SMALL, *extra])
        generate_dataset(cfg, episodes=4, seed=0, out=root / name)
        out[name] = root / name
    return out


def test_stop_samples_are_counted_and_leave_the_rft_shards_unchanged(datasets: dict[str, Path]) -> None:
    on, off = read_manifest(datasets["on"]), read_manifest(datasets["off"])
    assert [sh["sha256"] for sh in on["shards"]] == [sh["sha256"] for sh in off["shards"]]  # RFT bytes unchanged
    assert all("stop_file" not in sh for sh in off["shards"]) and list(iter_stop_samples(datasets["off"])) == []
    stops = list(iter_stop_samples(datasets["on"]))
    c = on["counts"]
    assert c["stop_positives"] == sum(s.label == 1 for s in stops) > 0
    assert c["stop_negatives"] == sum(s.label == 0 for s in stops) == c["stop_positives"]  # 1 per positive
    assert c["stop_dropped_negatives"] > 0
    assert sum(sh.get("stop_rows", 0) for sh in on["shards"]) == len(stops)
    assert all(s.label == 0 or s.goal_distance <= 1.0 for s in stops)
    assert len(list(iter_samples(datasets["on"]))) == len(list(iter_samples(datasets["off"])))
    r2 = read_manifest(datasets["ratio2"])["counts"]
    assert r2["stop_positives"] == c["stop_positives"]
    assert c["stop_negatives"] < r2["stop_negatives"] <= 2 * r2["stop_positives"]
    assert r2["stop_negatives"] + r2["stop_dropped_negatives"] == c["stop_negatives"] + c["stop_dropped_negatives"]


def test_a_damaged_stop_shard_is_refused(datasets: dict[str, Path], tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(datasets["on"], copy)
    assert verify_shards(copy)
    shard = next(sh for sh in json.loads((copy / "manifest.json").read_text())["shards"] if sh.get("stop_file"))
    path = copy / shard["stop_file"]
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="stop-"):
        verify_shards(copy)
    with pytest.raises(DatasetError, match="sha256"):
        list(iter_stop_samples(copy))


def test_data_stats_counts_the_stop_samples(datasets: dict[str, Path], tmp_path: Path) -> None:
    from compassnav.data.stats import write_stats

    st, _ = write_stats(datasets["on"], tmp_path / "stats")
    c = read_manifest(datasets["on"])["counts"]
    assert (st.stop_samples, st.stop_positives) == (c["stop_positives"] + c["stop_negatives"], c["stop_positives"])
    assert st.samples == len(list(iter_samples(datasets["on"])))
    md = (tmp_path / "stats" / "stats.md").read_text()
    assert f"| {c['stop_positives']} / {c['stop_negatives']} ({c['stop_dropped_negatives']}) |" in md


def test_resume_regenerates_a_damaged_stop_shard(datasets: dict[str, Path], tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(datasets["on"], copy)
    before = read_manifest(copy)
    name = before["shards"][0]["stop_file"]
    (copy / name).write_bytes(b"not parquet")
    cfg = load_config(GenDataConfig, None, SMALL)
    after = generate_dataset(cfg, episodes=4, seed=0, out=copy, resume=True)
    assert after["shards"] == before["shards"] and after["counts"] == before["counts"]
    assert verify_shards(copy) and len(list(iter_stop_samples(copy))) == len(list(iter_stop_samples(datasets["on"])))
