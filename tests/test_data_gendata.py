"""GenData on the procedural simulator: samples, backtracking lineage, IIN composites,
same dataset whatever the parallelism (processes, Ray), CLI."""

from __future__ import annotations

import io
import itertools
from pathlib import Path

import pytest
from PIL import Image
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.config import ConfigError, load_config
from compassnav.data.config import GenDataConfig
from compassnav.data.generate import generate_dataset
from compassnav.data.parallel import UnitRunner
from compassnav.data.writer import iter_samples, shard_paths
from compassnav.prompts import goal_display_name

SMALL = ["sim.camera.res_factor=12", "split=val", "units_per_shard=2"]


@pytest.fixture(scope="module")
def runner() -> UnitRunner:
    r = UnitRunner(load_config(GenDataConfig, None, SMALL), seed=0)
    yield r
    r.close()


def test_objectnav_units(runner: UnitRunner) -> None:
    results = [runner.run(u) for u in range(8)]
    assert all(r.stats.error is None for r in results)
    assert sum(r.stats.success for r in results) >= 7  # the oracle-greedy agent reaches the goal
    samples = [s for r in results for s in r.samples]
    assert len({s.sample_id for s in samples}) == len(samples)
    branches = [s for s in samples if s.provenance.branch != "0"]
    assert branches, "no backtracking branch in 8 episodes"
    for s in samples:
        assert s.candidates[0].id == 0 and s.candidates[s.optimal_id].distance == min(d for d in s.distances if d is not None)
        assert s.prompt_version and f"has {len(s.candidates) - 1} potential actions" in s.user_prompt
        assert Image.open(io.BytesIO(s.image)).size == (160, 90)
    for b in branches:  # lineage: the branch starts right after its parent's branch step
        assert b.provenance.parent_branch is not None and b.step > b.provenance.branch_step
        assert b.provenance.branch == f"{b.provenance.parent_branch}.{b.provenance.branch_step}"
    st = results[0].stats
    assert st.trajectories >= 1 and 0.0 < st.spl <= 1.0


def test_the_runner_cache_serves_sampling_and_the_agent(runner: UnitRunner) -> None:
    """The agent uses the (initially empty, hence falsy) cache it is given: each goal set's
    distance field is built once, by the sampler, and the agent's oracle hits it."""
    assert runner.agent.fields is runner.fields
    runner.run(0)
    assert runner.fields.hits >= 1 and runner.fields.misses == len(runner.fields)


def test_gendata_turns_by_the_simulators_turn_size() -> None:
    """``sim.agent.turn_deg=15``: the policy predicts and the agent moves with 15-degree turns
    (decision yaws differ by whole 15-degree steps, not all of them whole 30s)."""
    import math

    turn = 15.0
    r = UnitRunner(load_config(GenDataConfig, None, SMALL + [f"sim.agent.turn_deg={turn}", "backtracking.enabled=false"]),
                   seed=0)
    try:
        res = [r.run(u) for u in range(2)]
        assert r.sim.kinematics.config.turn_deg == turn
    finally:
        r.close()
    assert all(x.stats.error is None and x.stats.success for x in res)
    steps = [math.degrees(math.remainder(b.pose[2] - a.pose[2], 2 * math.pi)) / turn
             for x in res for a, b in itertools.pairwise(x.samples)]
    assert steps and all(abs(k - round(k)) < 1e-6 for k in steps)
    assert any(round(k) % 2 for k in steps)


def test_loop_filter_sees_one_record_per_decision(monkeypatch: pytest.MonkeyPatch) -> None:
    """``loop_check`` reads N positions and N moves, one per executed decision, escape
    decisions (which record no sample) included (habitat's level view without default
    arrows, where the oracle escapes often; the authors' view rarely needs to)."""
    import compassnav.data.gendata as gendata

    seen: list[tuple[int, int]] = []

    def spy(positions, moved, config):
        seen.append((len(positions), len(moved)))
        return real(positions, moved, config)

    real = gendata.loop_check
    monkeypatch.setattr(gendata, "loop_check", spy)
    habitat = ["sim.profile=habitat-objectnav", "sim.camera.width=160", "sim.camera.height=120",
               "rollout.apm.fallback_arrows=false", "split=val"]
    runner = UnitRunner(load_config(GenDataConfig, None, habitat), seed=0)
    try:
        results = [runner.run(u) for u in range(4)]
    finally:
        runner.close()
    assert sum(r.stats.filtered.get("escape_decision", 0) for r in results) > 0, "no escape in 4 episodes"
    assert seen and all(n_pos == n_moved for n_pos, n_moved in seen), seen


def test_iin_composite_and_goal_image() -> None:
    r = UnitRunner(load_config(GenDataConfig, None, SMALL + ["task=iin"]), seed=0)
    try:
        results = [r.run(u) for u in range(3)]
    finally:
        r.close()
    samples = [s for res in results for s in res.samples]
    assert samples and all(s.task == "iin" and s.goal_image is not None for s in samples)
    w, h = Image.open(io.BytesIO(samples[0].image)).size
    assert w > 2 * 160 and h > 90  # view + goal image on a white border
    goal = goal_display_name(samples[0].goal)
    assert "GOAL IMAGE" in samples[0].user_prompt and f"(the {goal})" in samples[0].user_prompt


def test_bad_config_is_a_clear_error() -> None:
    with pytest.raises(ConfigError, match="backtracking.certainty_threshold"):
        load_config(GenDataConfig, None, ["backtracking.certainty_threshold=2"])
    with pytest.raises(ConfigError, match="nonsense"):
        load_config(GenDataConfig, None, ["nonsense=1"])


def test_greedy_policy_settings_from_the_cli_overrides() -> None:
    """The step choice is decision.greedy's policy; its settings are the ``greedy:`` section."""
    cfg = load_config(GenDataConfig, None, ["greedy.visit_penalty=0.25", "greedy.escape=primitive",
                                            "greedy.escape_trigger=turn_twice"])
    assert (cfg.greedy.visit_penalty, cfg.greedy.escape, cfg.greedy.escape_trigger) == (0.25, "primitive", "turn_twice")
    assert load_config(GenDataConfig, None, ["greedy.escape=none"]).greedy.escape == "none"
    with pytest.raises(ConfigError, match="greedy.bogus"):
        load_config(GenDataConfig, None, ["greedy.bogus=1"])
    with pytest.raises(ConfigError, match="greedy.escape"):
        load_config(GenDataConfig, None, ["greedy.escape=sideways"])


@pytest.mark.slow  # spawns worker processes that each build a simulator
def test_workers_do_not_change_the_dataset(tmp_path: Path) -> None:
    cfg = load_config(GenDataConfig, None, SMALL)
    m1 = generate_dataset(cfg, episodes=4, seed=5, out=tmp_path / "w1", workers=1)
    m2 = generate_dataset(cfg, episodes=4, seed=5, out=tmp_path / "w2", workers=2)
    assert m1["counts"] == m2["counts"] and m1["counts"]["samples"] > 0
    assert [p.read_bytes() for p in shard_paths(tmp_path / "w1")] == [p.read_bytes() for p in shard_paths(tmp_path / "w2")]


@pytest.mark.slow
def test_ray_local_two_cpus_same_dataset(tmp_path: Path) -> None:
    import ray  # noqa: F401
    cfg = load_config(GenDataConfig, None, SMALL)
    m1 = generate_dataset(cfg, episodes=3, seed=2, out=tmp_path / "local", workers=1)
    m2 = generate_dataset(cfg, episodes=3, seed=2, out=tmp_path / "ray", workers=2, ray_address="local")
    assert m2["last_run"]["ray"] and m1["counts"] == m2["counts"]
    assert [p.read_bytes() for p in shard_paths(tmp_path / "local")] == [p.read_bytes() for p in shard_paths(tmp_path / "ray")]


def test_cli_generate_export_stats(tmp_path: Path) -> None:
    cli = CliRunner()
    args = ["data", "generate", "--episodes", "2", "--seed", "0", "--out", str(tmp_path / "rft"), "--quiet"]
    for kv in SMALL:
        args += ["-s", kv]
    res = cli.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "samples" in res.output and "SR" in res.output
    res = cli.invoke(app, args)
    assert res.exit_code == 2 and "--resume" in res.output
    res = cli.invoke(app, [*args, "-s", "bogus.key=1"])
    assert res.exit_code == 2 and "bogus" in res.output
    res = cli.invoke(app, ["data", "export", str(tmp_path / "rft"), "--format", "easyr1", "--out", str(tmp_path / "e")])
    assert res.exit_code == 0, res.output
    res = cli.invoke(app, ["data", "stats", str(tmp_path / "rft"), "--out", str(tmp_path / "st")])
    assert res.exit_code == 0 and (tmp_path / "st" / "stats.md").exists()
    assert len(list(iter_samples(tmp_path / "rft"))) > 0


def test_fast_execute_matches_stepping_the_simulator() -> None:
    out = []
    for fast in ("true", "false"):
        r = UnitRunner(load_config(GenDataConfig, None, SMALL + [f"rollout.fast_execute={fast}"]), seed=0)
        try:
            out.append([r.run(u) for u in (0, 1)])
        finally:
            r.close()
    for a, b in zip(*out, strict=True):
        assert a.stats == b.stats
        assert [(s.sample_id, s.pose, s.candidates, s.image) for s in a.samples] == [(s.sample_id, s.pose, s.candidates, s.image) for s in b.samples]


def test_jpeg_images_are_the_bytes_pillow_writes() -> None:
    """Sample JPEGs go through OpenCV (no copy into a Pillow image first) and are the bytes
    Pillow writes with the same quality: same libjpeg defaults (the pinned shard digests in
    test_data_provenance rely on it); PNGs stay lossless."""
    import numpy as np

    from compassnav.data.gendata import encode_image

    rng = np.random.default_rng(0)
    smooth = np.clip(np.cumsum(rng.integers(-3, 4, size=(90, 160, 3)), axis=1) + 128, 0, 255).astype(np.uint8)
    for quality in (75, 95):
        cfg = load_config(GenDataConfig, None, SMALL + [f"jpeg_quality={quality}"])
        for img in (smooth, rng.integers(0, 256, size=(54, 96, 3), dtype=np.uint8)):
            buf = io.BytesIO()
            Image.fromarray(img).save(buf, format="JPEG", quality=quality)
            assert encode_image(img, cfg) == buf.getvalue()
    png = load_config(GenDataConfig, None, SMALL + ["image_format=png"])
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(encode_image(smooth, png)))), smooth)
