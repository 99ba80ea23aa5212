"""The decision layer on the procedural simulator: property tests over random poses in
many houses, and the oracle-greedy agent's success rate (slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.decision import ESCAPE_ID, ExploredMap, execute, propose
from compassnav.decision.controller import dry_run
from compassnav.decision.oracle import annotate, reached_points
from compassnav.rollout import OracleAgentConfig, oracle_greedy, summarize
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.geodesic import DistanceField, DistanceFieldCache
from compassnav.sim.procedural.scenes import scene_id
from compassnav.sim.procedural.simulator import ProceduralSimulator
from compassnav.sim.types import Pose, PrimitiveAction


@pytest.fixture(scope="module")
def sim():
    s = ProceduralSimulator(SimConfig.model_validate({"camera": {"res_factor": 12}}))
    yield s
    s.close()


def test_candidates_navigable_and_reachable_or_collision_reported(sim):
    rng = np.random.default_rng(0)
    n_cands = n_clean = 0
    for house_idx in range(6):
        sid = scene_id("val", house_idx)
        house = sim.load_house(sid)
        free = house.navgrid.free_points()
        for _ in range(5):
            p = free[rng.integers(len(free))]
            pose = Pose(float(p[0]), float(p[1]), float(rng.uniform(-math.pi, math.pi)))
            obs = sim.reset_to(sid, pose)
            emap = ExploredMap.for_navgrid(house.navgrid)
            emap.update(obs.depth, sim.camera, pose)
            cands = propose(obs.depth, sim.camera, pose, emap)
            assert [c.id for c in cands] == list(range(len(cands)))
            landings = np.array([c.landing for c in cands[1:]]).reshape(-1, 2)
            nav = house.navgrid.is_navigable(landings)
            for c, ok in zip(cands[1:], nav, strict=True):
                n_cands += 1
                sim.reset_to(sid, pose)
                ex = execute(sim, c.action)
                # the grid dry run of Algorithm 1 replays the simulator's own kinematics: exact
                expect = dry_run(sim.kinematics, pose, c.action)
                assert (ex.final_pose.x, ex.final_pose.y) == (expect.x, expect.y)
                asked = 0.25 * math.ceil(c.r / 0.25 - 1e-9)
                reached_all = abs(ex.moved - asked) < 1e-3
                # either it got all the way (no collision) or the collision was reported
                assert reached_all == (ex.collisions == 0)
                n_clean += int(ok and reached_all)
    assert n_cands > 30
    # the landing points are on free floor and reached without collision in most cases
    # (Algorithm 1 turns in whole 30 deg steps, so the path is not exactly the ray checked)
    assert n_clean / n_cands > 0.7


def test_greedy_reached_points_match_the_simulator_even_when_parked_at_a_wall(sim):
    """The greedy agent scores each candidate by the point it really reaches; that
    prediction must equal where the simulator puts the agent, including from a pose
    parked against a wall (1e-6 m from a blocked cell, where a diagonal move clips the
    cell's corner: the case the sampled dry run gets wrong)."""
    rng = np.random.default_rng(1)
    n_checked = n_parked = 0
    for house_idx in range(4):
        sid = scene_id("val", house_idx)
        house = sim.load_house(sid)
        free = house.navgrid.free_points()
        for _ in range(4):
            p = free[rng.integers(len(free))]
            pose = Pose(float(p[0]), float(p[1]), float(rng.uniform(-math.pi, math.pi)))
            sim.reset_to(sid, pose)
            # walk straight until blocked: the agent then rests against the wall
            for _ in range(40):
                if sim.step(PrimitiveAction.MOVE_FORWARD).collided:
                    n_parked += 1
                    break
            for yaw in np.linspace(-math.pi, math.pi, 5)[:-1]:
                here = Pose(sim.pose.x, sim.pose.y, float(yaw))
                obs = sim.reset_to(sid, here)
                emap = ExploredMap.for_navgrid(house.navgrid)
                emap.update(obs.depth, sim.camera, here)
                cands = propose(obs.depth, sim.camera, here, emap)
                ends = reached_points(sim.kinematics, cands, here)
                if yaw == -math.pi:  # the oracle's reached-point annotation: same dry run
                    goal = free[:1]
                    field = DistanceField(house.navgrid, goal)
                    via_grid = annotate(cands, here, field, reached_by=sim.kinematics)
                    assert via_grid == annotate(cands, here, field, reached_by=sim)
                for c, end in zip(cands, ends, strict=True):
                    sim.reset_to(sid, here)
                    got = execute(sim, c.action).final_pose
                    assert math.hypot(got.x - end[0], got.y - end[1]) < 1e-9
                    n_checked += 1
    assert n_parked >= 8 and n_checked > 50


def _greedy_success(sim, split: str, houses: range) -> tuple[int, int, int, int]:
    cache = DistanceFieldCache()
    n, ok, escapes, decisions = len(houses), 0, 0, 0
    for i in houses:
        sid = scene_id(split, i)
        house = sim.load_house(sid)
        ep = sample_objectnav_episodes(sid, house.navgrid, house.objects, 1, seed=0, config=sim.config.episodes, cache=cache)[0]
        out = summarize(oracle_greedy(sim, ep, fields=cache))
        ok += int(out.success)
        escapes += out.escapes
        decisions += out.decisions
    return n, ok, escapes, decisions


@pytest.mark.slow
def test_oracle_greedy_success_rate(sim):
    """Issue 3: the oracle-greedy agent reaches the goal in at least 95% of val episodes
    (one ObjectNav episode in each of the first 40 val houses, 160x120 frames)."""
    n, ok, escapes, decisions = _greedy_success(sim, "val", range(40))
    print(f"oracle-greedy success: {ok}/{n}; escape moves {escapes}/{decisions} decisions")
    assert ok / n >= 0.95
    # the escape rule is a recovery, not the policy: most decisions take a candidate
    # (measured: 121 escapes in 465 decisions)
    assert escapes < 0.5 * decisions


@pytest.mark.slow
def test_oracle_greedy_success_rate_on_held_out_houses(sim):
    """The policy's defaults were tuned on val houses 0-39: check them on houses they never
    saw (the test split)."""
    n, ok, _, _ = _greedy_success(sim, "test", range(30))
    print(f"oracle-greedy success on test houses: {ok}/{n}")
    assert ok / n >= 0.95


def test_gendata_follows_the_same_greedy_policy():
    """One oracle-greedy policy: GenData's root trajectory makes exactly the decisions
    ``run_oracle_greedy`` (``compassnav decide``) makes, and records a sample at each of
    them except the escape moves (which are no candidate, so they carry no label). On
    habitat's level view without default arrows, where the oracle often needs escapes."""
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig
    from compassnav.data.parallel import UnitRunner
    from compassnav.decision import ActionProposalConfig
    from compassnav.rollout import RolloutConfig

    view = ["profile=habitat-objectnav", "camera.width=160", "camera.height=120"]
    gcfg = load_config(GenDataConfig, None, [f"sim.{v}" for v in view] + [
        "split=val", "episodes_per_scene=1", "backtracking.enabled=false", "rollout.apm.fallback_arrows=false"])
    agent = OracleAgentConfig(rollout=RolloutConfig(apm=ActionProposalConfig(fallback_arrows=False)))
    sim = ProceduralSimulator(gcfg.sim)
    runner = UnitRunner(gcfg, seed=0)
    cache = DistanceFieldCache()
    n_escapes = 0
    try:
        for i in range(3):
            sid = scene_id("val", i)
            house = sim.load_house(sid)
            ep = sample_objectnav_episodes(sid, house.navgrid, house.objects, 1, seed=0, config=sim.config.episodes, cache=cache)[0]
            steps = list(oracle_greedy(sim, ep, agent, cache))
            res = runner.run(i)
            assert res.stats.error is None and res.stats.success
            expect, seen = [], set()
            for r in steps:  # GenData records each state once, and no escape move
                if not r.choice.escape and tuple(r.pose.to_list()) not in seen:
                    expect.append((r.view.step, r.pose.to_list()))
                    seen.add(tuple(r.pose.to_list()))
            assert [(s.step, list(s.pose)) for s in res.samples] == expect
            escapes = sum(r.choice.escape for r in steps)
            assert res.stats.filtered.get("escape_decision", 0) == escapes
            n_escapes += escapes
    finally:
        runner.close()
        sim.close()
    assert n_escapes > 0


def test_decide_cli_json_shows_escape_steps(tmp_path):
    """``compassnav decide --json``: an escape step has chosen_id -1 and its (r, theta);
    every step's image is written (the escape image carries an ESCAPE caption)."""
    import json

    from typer.testing import CliRunner

    from compassnav.cli.main import app

    args = ["decide", "--split", "val", "--episode", "0", "--steps", "6", "--out", str(tmp_path), "--json",
            "-s", "profile=habitat-objectnav", "-s", "camera.width=160", "-s", "camera.height=120"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    rows = [json.loads(line) for line in res.output.splitlines() if line.startswith("{")]
    assert rows and all((tmp_path / f"step_{r['step']:03d}.png").exists() for r in rows)
    escapes = [r for r in rows if r["chosen_id"] == ESCAPE_ID]
    assert escapes, "episode 0 escapes within 6 decisions"
    for r in escapes:
        assert r["escape"]["r"] > 0 and "ESCAPE" in r["escape"]["caption"]
    for r in rows:
        if r["chosen_id"] != ESCAPE_ID:
            assert r["escape"] is None and 0 <= r["chosen_id"] < len(r["candidates"])
    # each candidate's numbered disc in pixels of the saved image, whole inside it
    from PIL import Image

    for r in rows:
        w, h = r["image_size"]
        assert Image.open(r["image"]).size == (w, h) == (160, 120)
        for c in r["candidates"]:
            u, v = c["pixel"]
            assert 0 < u < w - 1 and 0 < v < h - 1


TURN_15 = 15.0  # not the paper's 30: a setting only the simulator's config carries


def _check_turns_match(rows, turn_deg):
    """Each decision's turn primitives are Algorithm 1's for the simulator's turn size."""
    for theta, prims in rows:
        want = math.ceil(abs(math.degrees(theta)) / turn_deg - 1e-9)
        assert sum(p != "MOVE_FORWARD" for p in prims) == want


def test_greedy_moves_and_predicts_with_the_simulators_turn_size():
    """Turn and step sizes come from the simulator: on a 15-degree simulator the agent
    executes 15-degree turns, and the point it predicted for the chosen action (its
    ``reached_distances``) is where the simulator put it."""
    s = ProceduralSimulator(SimConfig.model_validate({"camera": {"res_factor": 12},
                                                      "agent": {"turn_deg": TURN_15}}))
    try:
        sid = scene_id("val", 1)
        house = s.load_house(sid)
        cache = DistanceFieldCache()
        ep = sample_objectnav_episodes(sid, house.navgrid, house.objects, 1, seed=0, config=s.config.episodes, cache=cache)[0]
        recs = list(oracle_greedy(s, ep, fields=cache, max_decisions=12))
        assert s.kinematics.config.turn_deg == TURN_15
        field = cache.get(house.navgrid, ep.goal_view_points)
        rows, n_turned = [], 0
        for r in recs:
            action = r.choice.action
            rows.append((action.theta, [p.name for p in r.execution.primitives]))
            n_turned += int(action.theta != 0.0)
            turns = round(math.degrees(abs(math.remainder(r.execution.final_pose.yaw - r.pose.yaw, 2 * math.pi))) / TURN_15)
            assert turns <= 12  # yaw moves in whole 15-degree steps
            if not r.choice.escape:
                here = field.lookup(np.array([[r.execution.final_pose.x, r.execution.final_pose.y]]))[0]
                assert here == pytest.approx(r.choice.reached[r.choice.candidate_id], abs=1e-9)
        _check_turns_match(rows, TURN_15)
        assert n_turned > 0
    finally:
        s.close()


def test_decide_cli_uses_the_simulators_turn_size(tmp_path):
    """``compassnav decide -s agent.turn_deg=15`` turns in 15-degree steps (it used 30)."""
    import json

    from typer.testing import CliRunner

    from compassnav.cli.main import app

    args = ["decide", "--split", "val", "--episode", "1", "--steps", "6", "--out", str(tmp_path), "--json",
            "-s", "camera.res_factor=12", "-s", f"agent.turn_deg={TURN_15}"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    rows = [json.loads(line) for line in res.output.splitlines() if line.startswith("{")]
    acts = [(r["escape"]["theta"] if r["chosen_id"] == ESCAPE_ID else r["candidates"][r["chosen_id"]]["theta"],
             r["primitives"]) for r in rows]
    assert any(t != 0.0 for t, _ in acts)
    for theta, prims in acts:  # Algorithm 1 with 15-degree turns: ceil(|theta| / 15 deg) turns
        t = abs(math.degrees(theta)) / TURN_15
        whole = abs(t - round(t)) < 1e-2  # JSON rounds theta to 1e-4 rad (escapes turn whole steps)
        assert sum(p != "MOVE_FORWARD" for p in prims) == (round(t) if whole else math.ceil(t))


def test_the_apm_clears_the_simulated_agents_radius_unless_set():
    """``rollout.apm.agent_radius`` is derived from the simulator (None), never a copy that
    must be kept equal; 0 keeps VLMNav's line rays."""
    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig

    cfg = load_config(GenDataConfig, None, ["sim.agent.radius=0.2"])
    assert cfg.rollout.apm.agent_radius is None
    assert cfg.rollout.apm.for_agent(cfg.sim.agent.radius).agent_radius == 0.2
    line = load_config(GenDataConfig, None, ["rollout.apm.agent_radius=0"]).rollout.apm
    assert line.for_agent(0.2).agent_radius == 0.0
