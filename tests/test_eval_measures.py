"""Evaluation measures against hand-computed trajectories on the flat-world backend: a
straight corridor walked by default moves, and a detour (turn around, back off, turn
again, come back); decisions, primitive steps, invalid rate, stop calls, lenient and
strict success, SPL, soft SPL and outcome labels."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from compassnav.decision.oracle import EpisodeOracle
from compassnav.eval.chooser import EvalChooser
from compassnav.eval.config import ArtifactConfig
from compassnav.eval.logs import StepLog
from compassnav.eval.measures import EvalTally, eval_measures, outcome_label
from compassnav.policy import PolicyInput, PolicyOutput, StopAnswer, StopInput
from compassnav.policy.history import History, HistoryConfig
from compassnav.policy.rules import EpisodeRules
from compassnav.rollout import EpisodeRunner, Outcome, RolloutConfig
from compassnav.sim.config import SimConfig
from compassnav.sim.types import Episode, Pose
from flatworld import FlatWorldSimulator

FORWARD = 0.25
TURN = math.radians(30.0)
GOAL = (3.9, 0.9)  # in the corridor of flat/val/1 (inner faces y = 0.2 .. 1.6)
TOL = 0.03  # fast-marching geodesic error on 5 cm cells


class Scripted:
    """Answers from a script: an int is that id, anything else is invalid text."""

    name = "scripted"

    def __init__(self, script: list) -> None:
        self.script, self.calls = list(script), 0

    def begin_episode(self, episode_id: str) -> None:
        pass

    def act(self, inp: PolicyInput) -> PolicyOutput:
        a = self.script[min(self.calls, len(self.script) - 1)]
        self.calls += 1
        return PolicyOutput(f"<think/><answer>{a}</answer>", a) if isinstance(a, int) else PolicyOutput(str(a), None)

    def close(self) -> None:
        pass


class StopAt:
    """A model-like Stop Agent (not the oracle): "stop" from call ``at`` on."""

    name = "stop-at"
    is_model = True

    def __init__(self, at: int | None) -> None:
        self.at, self.calls = at, 0

    def ask(self, inp: StopInput) -> StopAnswer:
        self.calls += 1
        yes = self.at is not None and self.calls >= self.at
        return StopAnswer(f"<answer>{int(yes)}</answer>", yes)

    def close(self) -> None:
        pass


def run(tmp: Path, start: Pose, policy, stop, decisions: int | None, lenient: bool, protocol: str = "auto"):
    sim = FlatWorldSimulator(SimConfig(profile="habitat-objectnav", camera={"width": 96, "height": 72}))
    ep = Episode("hand", "flat/val/1", "objectnav", start, "sofa", (2,), np.array([GOAL]),
                 GOAL[0] - start.x, GOAL[0] - start.x)
    runner = EpisodeRunner(sim, RolloutConfig())
    sim.load_scene(ep.scene_id)
    oracle = EpisodeOracle(sim.navgrid, ep.goal_view_points)
    tally = EvalTally()
    rules = EpisodeRules(lenient=lenient, stop_protocol=protocol, max_decisions=decisions)
    chooser = EvalChooser(sim, ep, oracle, policy, stop, rules, History(HistoryConfig()), tally,
                          StepLog(tmp / "ep", ArtifactConfig(frames=False, video=False)))
    measures, bind = eval_measures(tally, lenient)
    rollout = runner.rollout(ep, chooser, oracle, max_decisions=decisions, auto_stop=False, measures=measures)
    if bind is not None:
        bind.bind(rollout)
    poses = [step.execution.final_pose for step in rollout]
    m = rollout.measures.values()
    return m, rollout, poses, outcome_label(rollout.outcome, bool(m["success"]))


@pytest.mark.parametrize("lenient", [False, True])
def test_straight_corridor_of_default_moves(tmp_path: Path, lenient: bool) -> None:
    """8 invalid answers: 8 default moves of 0.2 m, each one 0.25 m primitive step."""
    start = Pose(1.0, 0.9, 0.0)
    m, rollout, poses, label = run(tmp_path, start, Scripted(["garbage"]), StopAt(None), 8, lenient)
    assert [round(p.x, 4) for p in poses] == [round(1.0 + FORWARD * (k + 1), 4) for k in range(8)]
    assert (m["decisions"], m["primitive_steps"], m["invalid_rate"], m["stop_calls"]) == (8, 8, 1.0, 8)
    assert rollout.outcome is Outcome.DECISION_CAP and rollout.steps_used == 8
    shortest, p, d = 2.9, 8 * FORWARD, 0.9  # start geodesic, path, final distance to (3.9, 0.9) from x = 3.0
    assert m["path_length"] == pytest.approx(p)
    assert m["distance_to_goal"] == pytest.approx(d, abs=TOL)
    assert m["soft_spl"] == pytest.approx((1 - d / shortest) * shortest / max(shortest, p), abs=TOL)
    if lenient:  # the authors' code scores the episode by where it ended
        assert (m["success"], label) == (1.0, "success") and m["spl"] == pytest.approx(shortest / max(shortest, p))
    else:  # no STOP: no success
        assert (m["success"], m["spl"], label) == (0.0, 0.0, "decision_cap")


def test_detour_turn_around_cooldown_and_stop(tmp_path: Path) -> None:
    """Turn around (6 turns), 3 default moves back, turn around again (the cooldown has
    passed), 10 moves forward, then the Stop Agent says stop twice (two-call protocol)."""
    start = Pose(2.0, 0.9, 0.0)
    script = [0, "x", "x", "x", 0, *(["x"] * 10), 2]
    policy, stop = Scripted(script), StopAt(16)
    m, rollout, poses, label = run(tmp_path, start, policy, stop, None, False)
    turns = math.ceil(math.pi / TURN - 1e-9)
    xs = [round(p.x, 4) for p in poses]
    assert xs[0] == 2.0 and xs[1:4] == [1.75, 1.5, 1.25] and xs[4] == 1.25 and xs[14] == 3.75
    assert rollout.outcome is Outcome.STOPPED and stop.calls == 17
    # decision 16 (index 15) is taken on the default arrows: the scripted answer 2 is the
    # +11.5 deg arrow of 1.5 m, which the corridor cuts short
    assert m["decisions"] == 16 and m["stop_calls"] == 17 and m["invalid_rate"] == pytest.approx(13 / 16)
    default = poses[15]
    ran = round(math.hypot(default.x - poses[14].x, default.y - poses[14].y), 4)
    steps = 2 * turns + 3 + 10 + math.ceil(math.radians(11.5) / TURN) + math.ceil(1.5 / FORWARD)
    assert m["primitive_steps"] == steps == rollout.steps_used
    assert m["path_length"] == pytest.approx(13 * FORWARD + ran, abs=1e-6)
    shortest = GOAL[0] - start.x
    d = m["distance_to_goal"]  # from where the default arrow ended
    assert d == pytest.approx(math.hypot(GOAL[0] - default.x, GOAL[1] - default.y), abs=TOL)
    assert d < 1.0 and label == "success" and m["success"] == 1.0
    assert m["spl"] == pytest.approx(shortest / max(shortest, m["path_length"]))
    assert m["soft_spl"] == pytest.approx((1 - d / shortest) * shortest / max(shortest, m["path_length"]), abs=TOL)
    # the same walk stopped right after the turn-around: a false-positive stop
    m2, _, _, label2 = run(tmp_path, start, Scripted(script), StopAt(1), None, False, protocol="single_call")
    assert (label2, m2["success"], m2["spl"], m2["decisions"], m2["stop_calls"]) == ("false_positive_stop", 0.0, 0.0, 0, 1)


def _scored(tmp: Path, scoring: str, goal_xy: tuple[float, float] = (5.6, 3.8),
            habitat_radius: float = 0.1) -> tuple[dict, Outcome]:
    """One scripted walk in flat/val/0 (two rooms, a 1 m door at y 1.7..2.7 in the wall at
    x 5.0..5.2): five default moves east along y = 3.8 to x = 4.75, then STOP. The goal view
    point (5.6, 3.8) is behind the wall: 0.85 m straight, ~2.7 m round by the door."""
    sim = FlatWorldSimulator(SimConfig(profile="habitat-objectnav", camera={"width": 96, "height": 72}))
    sim.load_scene("flat/val/0")
    start, goal = Pose(3.5, 3.8, 0.0), np.array([goal_xy])
    oracle = EpisodeOracle(sim.navgrid, goal)
    l_start = float(oracle.distance(np.array([[start.x, start.y]]))[0])
    ep = Episode("wall", "flat/val/0", "objectnav", start, "sofa", (1,), goal, l_start, 2.1)
    tally = EvalTally()
    rules = EpisodeRules(stop_protocol="single_call")
    chooser = EvalChooser(sim, ep, oracle, Scripted(["x"]), StopAt(6), rules, History(HistoryConfig()), tally,
                          StepLog(tmp / scoring, ArtifactConfig(frames=False, video=False)))
    measures, _ = eval_measures(tally, scoring=scoring, habitat_radius=habitat_radius)
    rollout = EpisodeRunner(sim, RolloutConfig()).rollout(ep, chooser, oracle, auto_stop=False, measures=measures)
    poses = [round(step.execution.final_pose.x, 4) for step in rollout]
    assert poses == [3.75, 4.0, 4.25, 4.5, 4.75]
    return rollout.measures.values(), rollout.outcome


def test_the_same_walk_scored_by_the_paper_and_by_habitat_lab(tmp_path: Path) -> None:
    """Paper: min(geodesic, Euclidean) = 0.85 m < 1 m, a success, 5 steps (STOP free).
    habitat: geodesic only, ~2.7 m, a false-positive stop, 6 steps (STOP counted)."""
    paper, end_p = _scored(tmp_path, "paper")
    habitat, end_h = _scored(tmp_path, "habitat")
    assert end_p is end_h is Outcome.STOPPED
    euclid = 5.6 - 4.75
    assert paper["distance_to_goal"] == pytest.approx(euclid, abs=1e-9)
    assert habitat["distance_to_goal"] > 2.0  # round by the door
    assert (paper["success"], habitat["success"]) == (1.0, 0.0)
    assert (outcome_label(end_p, True), outcome_label(end_h, False)) == ("success", "false_positive_stop")
    assert paper["spl"] == pytest.approx(1.0) and habitat["spl"] == 0.0  # 1.25 m walked < the start's geodesic
    assert paper["path_length"] == habitat["path_length"] == pytest.approx(5 * FORWARD)
    assert paper["primitive_steps"] == habitat["primitive_steps"] == 5
    assert (paper["steps"], habitat["steps"]) == (5, 6)
    assert habitat["soft_spl"] < paper["soft_spl"]


def test_habitat_scoring_uses_habitat_labs_radius_of_a_tenth_of_a_metre(tmp_path: Path) -> None:
    """A view point 0.5 m from where the walk stops, in the same room: within the paper's
    1 m, outside habitat-lab's ObjectNav 0.1 m (objectnav.yaml), inside a 1 m habitat radius."""
    goal = (4.75, 3.3)
    paper, _ = _scored(tmp_path / "p", "paper", goal)
    habitat, _ = _scored(tmp_path / "h", "habitat", goal)
    wide, _ = _scored(tmp_path / "w", "habitat", goal, habitat_radius=1.0)
    assert habitat["distance_to_goal"] == pytest.approx(0.5, abs=0.05)
    assert (paper["success"], habitat["success"], wide["success"]) == (1.0, 0.0, 1.0)


def test_habitat_scoring_cannot_be_lenient() -> None:
    with pytest.raises(ValueError, match="requires STOP"):
        eval_measures(EvalTally(), lenient=True, scoring="habitat")
    with pytest.raises(ValueError, match="unknown scoring"):
        eval_measures(EvalTally(), scoring="vln")
