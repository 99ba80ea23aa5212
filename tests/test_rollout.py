"""The one episode loop and the one set of measures: values checked by hand, outcomes of
every way a rollout ends, on the flat-world backend (fast, analytic)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.decision import Choice, GroundTruth, PolarAction
from compassnav.decision.oracle import EpisodeOracle
from compassnav.rollout import (
    SPL,
    EpisodeRunner,
    EpisodeState,
    Measures,
    Outcome,
    PathLength,
    RolloutConfig,
    oracle_greedy,
    perceive_step,
    summarize,
)
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.navgrid import NavigableGrid
from compassnav.sim.types import Episode, Pose
from flatworld import FlatWorldSimulator

CELL = 0.05


def open_floor() -> NavigableGrid:
    """A 10 m x 4 m open floor: geodesic = straight-line distance."""
    return NavigableGrid(np.ones((80, 200), dtype=bool), (0.0, 0.0), CELL)


def episode(goal_x: float = 8.0, start_x: float = 1.0) -> Episode:
    goal = np.array([[goal_x, 2.0]])
    shortest = goal_x - start_x
    return Episode("e0", "open", "objectnav", Pose(start_x, 2.0, 0.0), "chair", (1,), goal, shortest, shortest)


def test_measures_follow_habitat_definitions_step_by_step():
    ep = episode()
    oracle = EpisodeOracle(open_floor(), ep.goal_view_points)
    state = EpisodeState(ep, oracle, 1.0, ep.start)
    m = Measures()
    m.reset(state)
    assert m["distance_to_goal"] == pytest.approx(7.0, rel=5e-3)
    assert (m["success"], m["path_length"], m["spl"], m["soft_spl"]) == (0.0, 0.0, 0.0, 0.0)
    # a detour: 2 m sideways and back is 4 m of path that brings nothing
    for pose, moved in [(Pose(1.0, 3.5, 0.0), 1.5), (Pose(1.0, 2.0, 0.0), 1.5), (Pose(7.5, 2.0, 0.0), 6.5)]:
        state.pose, state.moved = pose, moved
        m.update(state)
    assert m["path_length"] == pytest.approx(9.5)
    assert m["distance_to_goal"] == pytest.approx(0.5, abs=0.01)
    assert m["success"] == 0.0  # within 1 m but no STOP yet
    # soft SPL: (1 - d / l) * l / max(l, p)
    assert m["soft_spl"] == pytest.approx((1 - 0.5 / 7.0) * 7.0 / 9.5, abs=2e-3)
    state.moved, state.stopped = 0.0, True
    m.update(state)
    assert m["success"] == 1.0
    assert m["spl"] == pytest.approx(7.0 / 9.5)


def test_stop_outside_the_success_distance_fails_and_spl_is_zero():
    ep = episode()
    state = EpisodeState(ep, EpisodeOracle(open_floor(), ep.goal_view_points), 1.0, ep.start)
    m = Measures()
    m.reset(state)
    state.pose, state.moved, state.stopped = Pose(5.0, 2.0, 0.0), 4.0, True
    m.update(state)
    assert m["distance_to_goal"] == pytest.approx(3.0, rel=5e-3)
    assert (m["success"], m["spl"]) == (0.0, 0.0)
    assert m["soft_spl"] == pytest.approx(1 - 3.0 / 7.0, abs=5e-3)  # p = 4 < l: factor 1


def test_distance_to_goal_is_recomputed_only_when_the_agent_moved():
    ep = episode()
    calls = []

    class CountingOracle(EpisodeOracle):
        def goal_distance(self, pose):
            calls.append(pose)
            return super().goal_distance(pose)

    state = EpisodeState(ep, CountingOracle(open_floor(), ep.goal_view_points), 1.0, ep.start)
    m = Measures()
    m.reset(state)
    m.update(state)  # did not move (a turn)
    state.pose = Pose(2.0, 2.0, 0.0)
    m.update(state)
    assert len(calls) == 2


def test_measures_check_their_dependencies_once():
    with pytest.raises(ValueError, match="spl.*needs"):
        Measures([PathLength(), SPL()])  # success is missing


# ------------------------------------------------------------------ the runner
@pytest.fixture(scope="module")
def flat():
    sim = FlatWorldSimulator(SimConfig.model_validate({"profile": "habitat-objectnav", "camera": {"width": 160, "height": 120}}))
    sid = sim.scenes("val")[0]
    sim.load_scene(sid)
    eps = sample_objectnav_episodes(sid, sim.navgrid, sim.objects, 3, 0, sim.config.episodes,
                                    success_distance=sim.success_distance)
    yield sim, eps
    sim.close()


class Scripted:
    """A chooser that plays a fixed list of answers (None = give up)."""

    def __init__(self, answers):
        self.answers = list(answers)
        self.seen = []

    def choose(self, view):
        self.seen.append(view)
        return self.answers.pop(0) if self.answers else Choice.stop_here()

    def observed(self, step):
        pass


def test_every_way_a_rollout_ends(flat):
    sim, eps = flat
    ep = eps[0]
    forward = Choice(1, PolarAction(0.5, 0.0))
    runner = EpisodeRunner(sim, RolloutConfig(max_primitive_steps=5))
    r = runner.rollout(ep, Scripted([forward] * 10), auto_stop=False).run()
    assert r.outcome is Outcome.BUDGET and r.steps_used == 5 and r.decisions == 3  # 2 + 2 + 1 (truncated)
    r = EpisodeRunner(sim).rollout(ep, Scripted([forward] * 10), max_decisions=2, auto_stop=False).run()
    assert r.outcome is Outcome.DECISION_CAP and r.decisions == 2
    r = EpisodeRunner(sim).rollout(ep, Scripted([None]), auto_stop=False).run()
    assert r.outcome is Outcome.GAVE_UP and r.decisions == 0
    r = EpisodeRunner(sim).rollout(ep, Scripted([forward]), auto_stop=False).run()
    assert r.outcome is Outcome.STOPPED and r.decisions == 1
    assert r.measures["success"] == float(r.measures["distance_to_goal"] < sim.success_distance)


def test_views_carry_the_oracles_annotation_and_path_length_is_what_the_agent_moved(flat):
    sim, eps = flat
    chooser = Scripted([Choice(1, PolarAction(0.5, 0.0)), Choice(1, PolarAction(0.5, math.radians(90)))])
    rollout = EpisodeRunner(sim).rollout(eps[1], chooser, auto_stop=False)
    steps = list(rollout)
    assert [v.step for v in chooser.seen] == [0, 1, 2]
    for v in chooser.seen:
        assert len(v.distances) == len(v.candidates) and v.candidates[0].id == 0
        finite = [d for d in v.distances if d is not None]
        assert v.optimal_id is None or v.distances[v.optimal_id] == min(finite)
    assert rollout.measures["path_length"] == pytest.approx(sum(s.execution.moved for s in steps))
    assert rollout.steps_used == sum(s.execution.num_steps for s in steps)


def test_oracle_greedy_succeeds_with_the_oracles_stop(flat):
    sim, eps = flat
    out = [summarize(oracle_greedy(sim, ep)) for ep in eps]
    assert all(o.outcome is Outcome.STOPPED and o.success for o in out)
    for o in out:  # successful: soft SPL = (1 - d / l) x SPL with the final distance d < 1 m
        assert 0.0 < o.spl <= 1.0 and o.distance_to_goal < sim.success_distance
        assert o.soft_spl <= o.spl


def test_the_server_and_the_runner_perceive_with_one_step(flat):
    """``perceive_step`` is the loop's perceive (the runner's view) and the server's: without
    an oracle (a robot) the same candidates and explored map, only unannotated."""
    sim, eps = flat
    ep = eps[2]
    runner = EpisodeRunner(sim)
    oracle = runner.oracle(ep)
    apm = runner.config.apm.for_agent(sim.kinematics.config.radius)
    obs = sim.reset_to(ep.scene_id, ep.start)
    start = runner.start(ep)
    view = runner.perceive(ep, 0, obs, ep.start, start.explored, oracle, 0, apm)
    robot_map = runner.start(ep).explored
    seen = perceive_step(obs.depth, sim.camera, ep.start, robot_map, apm)
    assert [c.action for c in seen.candidates] == [c.action for c in view.candidates] and seen.candidates
    np.testing.assert_array_equal(robot_map.explored, view.explored.explored)
    assert robot_map.explored.any()  # the frame's floor is marked
    assert seen.distances is None and seen.optimal_id is None
    with pytest.raises(ValueError, match="oracle"):
        seen.view(ep, 0, obs, 0)
    assert view.distances == oracle.annotate(view.candidates, ep.start)
    assert view.optimal_id == min((d, c.id) for c, d in zip(view.candidates, view.distances, strict=True)
                                  if d is not None)[1]


def test_ground_truth_is_built_from_the_view_and_its_oracle(flat):
    """The one builder evaluation and the server beside a simulator both call."""
    sim, eps = flat
    ep = eps[0]
    runner = EpisodeRunner(sim)
    oracle = runner.oracle(ep)
    apm = runner.config.apm.for_agent(sim.kinematics.config.radius)
    obs = sim.reset_to(ep.scene_id, ep.start)
    view = runner.perceive(ep, 0, obs, ep.start, runner.start(ep).explored, oracle, 0, apm)
    truth = GroundTruth.of(view, oracle, sim.success_distance)
    assert truth.distances == view.distances
    assert truth.goal_distance == oracle.goal_distance(ep.start) > 0.0
    assert truth.success_distance == sim.success_distance
    assert truth.instance is obs.instance
    assert truth.goal_object_ids == tuple(ep.goal_object_ids)
    assert truth.annotate(view.candidates, ep.start) == view.distances
