"""Policies without a model: the baselines, spec strings, answer parsing, the oracle stop,
history variants and the evaluation's episode rules (default arrows, turn-around cooldown)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from compassnav.decision.actions import Candidate, PolarAction, turn_around_candidate
from compassnav.decision.config import ActionProposalConfig
from compassnav.policy import PolicyInput, Prompt, make_policy, parse_choice, parse_spec
from compassnav.policy.baselines import ForwardPolicy, OraclePolicy, RandomPolicy
from compassnav.policy.history import History, HistoryConfig, PastStep
from compassnav.policy.rules import default_arrows, offered
from compassnav.policy.stop import NeverStop, OracleStop, StopInput
from compassnav.prompts import answer_choice_regex
from compassnav.sim.types import Pose

POSE = Pose(0.0, 0.0, 0.0)


def cands(thetas: list[float]) -> list[Candidate]:
    out = [turn_around_candidate(POSE)]
    for i, t in enumerate(thetas, start=1):
        a = PolarAction(1.0, t)
        out.append(Candidate(i, a, a.landing(POSE), False))
    return out


def inp(c: list[Candidate], d: list[float | None] | None = None) -> PolicyInput:
    return PolicyInput(np.zeros((8, 8, 3), np.uint8), Prompt("s", "u"), c, d)


def test_oracle_takes_the_nearest_and_breaks_ties_by_id() -> None:
    c = cands([0.5, 0.0, -0.5])
    assert OraclePolicy().act(inp(c, [3.0, 2.0, 1.0, 1.0])).choice == 2
    assert OraclePolicy().act(inp(c, [None, None, None, None])).choice == 0
    out = OraclePolicy().act(inp(c, [3.0, None, 0.5, 1.0]))
    assert out.choice == 2 and parse_choice(out.text, [0, 1, 2, 3]) == 2
    with pytest.raises(ValueError, match="distances"):
        OraclePolicy().act(inp(c))


def test_forward_takes_the_smallest_turn() -> None:
    assert ForwardPolicy().act(inp(cands([0.6, -0.1, 0.1]))).choice == 2  # |-0.1| == |0.1|: lower id
    assert ForwardPolicy().act(inp(cands([]))).choice == 0


def test_first_and_longest_are_the_image_blind_heuristics() -> None:
    from compassnav.policy.baselines import FirstPolicy, LongestPolicy

    c = cands([0.6, -0.1, 0.1])
    assert FirstPolicy().act(inp(c)).choice == 1
    assert FirstPolicy().act(inp(c[:1])).choice == 0  # only the turn-around offered
    assert FirstPolicy().act(inp([c[0], c[3]])).choice == 3  # id 1 not offered: the lowest arrow
    long = [c[0], Candidate(1, PolarAction(0.9, 0.0), (0.9, 0.0), False),
            Candidate(2, PolarAction(1.7, 0.3), (1.7, 0.0), False), Candidate(3, PolarAction(1.7, -0.3), (1.7, 0.0), False)]
    assert LongestPolicy().act(inp(long)).choice == 2  # 1.7 m twice: the lower id
    assert LongestPolicy().act(inp(c[:1])).choice == 0


def test_random_is_uniform_over_offered_and_reseeded_per_episode() -> None:
    c = cands([0.5, 0.0, -0.5])
    p = RandomPolicy(seed=7)
    p.begin_episode("ep-a")
    a = [p.act(inp(c)).choice for _ in range(400)]
    p.begin_episode("ep-b")
    b = [p.act(inp(c)).choice for _ in range(400)]
    p.begin_episode("ep-a")
    assert [p.act(inp(c)).choice for _ in range(400)] == a != b
    counts = np.bincount(a, minlength=4)
    assert counts.min() > 60  # ~100 each
    offered_only = [Candidate(3, PolarAction(1.0, 0.1), (1.0, 0.0), False), Candidate(5, PolarAction(1.0, 0.2), (1.0, 0.0), False)]
    assert {p.act(inp(offered_only)).choice for _ in range(50)} == {3, 5}


def test_parse_choice_accepts_only_offered_ids() -> None:
    assert parse_choice("<think>x</think><answer>2</answer>", [0, 1, 2]) == 2
    assert parse_choice("<think>x</think><answer>7</answer>", [0, 1, 2]) is None
    assert parse_choice("I would go left", [0, 1]) is None
    assert parse_choice("<answer>1</answer><answer>2</answer>", [0, 1, 2]) is None


def test_specs_parse_and_unknown_ones_are_one_line_errors() -> None:
    assert parse_spec("openai:http://h:8000/v1#qwen").model == "qwen"
    assert str(parse_spec("openai:http://h:8000/v1")) == "openai:http://h:8000/v1"
    assert parse_spec("local:/tmp/ckpt").target == "/tmp/ckpt"
    for bad, msg in [("greedy", "unknown spec"), ("openai:", "needs a target"), ("openai:h:1", "http"),
                     ("oracle:x", "takes no argument")]:
        with pytest.raises(ValueError, match=msg):
            parse_spec(bad)
    with pytest.raises(ValueError, match="unknown spec"):
        parse_spec("random", ("oracle", "never"))
    assert make_policy(parse_spec("forward"), seed=0, openai_cfg=None, local_cfg=None, cache_path=None).name == "forward"


def test_answer_regex_allows_exactly_the_offered_ids() -> None:
    import re

    rx = re.compile(answer_choice_regex([0, 2, 10]))
    assert rx.fullmatch("<think>a\nb</think>\n<answer>10</answer>")
    assert rx.fullmatch("<think></think><answer>2</answer>")
    assert not rx.fullmatch("<think>a</think><answer>1</answer>")
    assert rx.fullmatch("<answer>2</answer>")  # the reasoning is optional (the format reward scores it)
    assert not rx.fullmatch("<answer>2</answer> and more")


def test_oracle_stop_needs_distance_and_a_visible_goal() -> None:
    mask = np.zeros((4, 4), np.int32)
    base = dict(image=np.zeros((4, 4, 3), np.uint8), prompt=Prompt("s", "u"), success_distance=1.0,
                goal_object_ids=(5,))
    assert not OracleStop().ask(StopInput(goal_distance=0.5, instance=mask, **base)).stop  # not visible
    mask[1, 1] = 5
    assert OracleStop().ask(StopInput(goal_distance=0.5, instance=mask, **base)).stop
    assert not OracleStop().ask(StopInput(goal_distance=1.0, instance=mask, **base)).stop  # strictly below
    assert not OracleStop(min_goal_pixels=2).ask(StopInput(goal_distance=0.5, instance=mask, **base)).stop
    assert not NeverStop().ask(StopInput(**base)).stop


def test_default_arrows_follow_vlmnav() -> None:
    hfov = math.radians(79.0)
    arrows = default_arrows(POSE, hfov, ActionProposalConfig())
    assert [c.id for c in arrows] == [0, 1, 2, 3, 4]
    assert [round(c.theta, 4) for c in arrows[1:]] == [round(t, 4) for t in
                                                        (0.35 * hfov, math.radians(11.5), -math.radians(11.5), -0.35 * hfov)]
    assert all(c.r == 1.5 for c in arrows[1:]) and arrows[0].is_turn_around
    assert np.allclose(arrows[2].landing, (1.5 * math.cos(math.radians(11.5)), 1.5 * math.sin(math.radians(11.5))))


def test_turn_around_cooldown() -> None:
    c = cands([0.3])
    assert [x.id for x in offered(c, 3, 3)] == [0, 1]
    assert [x.id for x in offered(c, 2, 3)] == [1]
    assert [x.id for x in offered(cands([]), 0, 3)] == [0]  # the only option stays


def test_history_variants() -> None:
    frame = np.ones((2, 2, 3), np.uint8)
    p = Prompt("sys", "user")
    none = History(HistoryConfig())
    none.add(PastStep(0, "1", 1.0, 0.2, frame))
    assert none.apply(p) == (p, [])
    text = History(HistoryConfig(kind="text", k=2))
    assert "first step" in text.apply(p)[0].user
    for i in range(3):
        text.add(PastStep(i, str(i), 1.0, 0.5, frame))
    user = text.apply(p)[0].user
    assert "step 0" not in user and "step 1: you chose action 1 (turn 29 deg left, then move 1.00 m)" in user
    frames = History(HistoryConfig(kind="frames", k=2))
    for i in range(3):
        frames.add(PastStep(i, str(i), 1.0, 0.0, frame * i))
    prompt, imgs = frames.apply(p)
    assert len(imgs) == 2 and imgs[0][0, 0, 0] == 1 and "first 2 image(s)" in prompt.user


def test_importing_policy_and_eval_loads_no_model_stack() -> None:
    code = ("import sys, compassnav.policy, compassnav.eval.run, compassnav.eval.decisions, compassnav.cli.eval\n"
            "print(','.join(m for m in ('torch', 'transformers', 'matplotlib', 'ray', 'httpx') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
