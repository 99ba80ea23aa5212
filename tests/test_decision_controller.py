"""Algorithm 1 (turn-then-move) exactly, and PolarAction normalisation."""

from __future__ import annotations

import math

import pytest

from compassnav.decision import PolarAction
from compassnav.decision.controller import num_primitive_steps, translate
from compassnav.sim.config import AgentConfig
from compassnav.sim.types import PrimitiveAction

L, R, F = PrimitiveAction.TURN_LEFT, PrimitiveAction.TURN_RIGHT, PrimitiveAction.MOVE_FORWARD


@pytest.mark.parametrize(
    "r, theta_deg, turns, forwards",
    [
        (0.0, 0.0, [], 0),  # no-op
        (1.0, 0.0, [], 4),  # straight: no turns
        (0.25, 0.0, [], 1),
        (0.26, 0.0, [], 2),  # ceil
        (1.7, 0.0, [], 7),
        (0.75, 0.0, [], 3),
        (1.0, 30.0, [L], 4),  # exactly one turn (float noise must not add one)
        (1.0, 31.0, [L, L], 4),  # ceil
        (1.0, 1.0, [L], 4),  # any positive angle turns at least once
        (1.0, -1.0, [R], 4),  # negative -> right
        (1.0, -30.0, [R], 4),
        (1.0, -61.0, [R, R, R], 4),
        (0.0, 180.0, [L] * 6, 0),  # turn around: pi stays +pi (left)
        (1.0, 270.0, [R] * 3, 4),  # > pi wraps to -90 deg: right
        (1.0, -270.0, [L] * 3, 4),  # < -pi wraps to +90 deg: left
        (1.0, 360.0, [], 4),  # full circle wraps to 0
        (1.2, 45.0, [L, L], 5),
    ],
)
def test_algorithm_1_table(r, theta_deg, turns, forwards):
    prims = translate(PolarAction(r, math.radians(theta_deg)))
    assert prims == turns + [F] * forwards
    assert num_primitive_steps(PolarAction(r, math.radians(theta_deg))) == len(turns) + forwards


def test_turns_before_forwards_and_custom_primitives():
    prims = translate(PolarAction(1.0, math.radians(-50)), AgentConfig(turn_deg=10, forward_step=0.5))
    assert prims == [R] * 5 + [F] * 2


def test_polar_action_normalises_and_validates():
    assert PolarAction(1.0, 3 * math.pi / 2).theta == pytest.approx(-math.pi / 2)
    assert PolarAction(0.0, -math.pi).theta == pytest.approx(math.pi)
    assert PolarAction(0.0, math.pi).theta == pytest.approx(math.pi)
    with pytest.raises(ValueError):
        PolarAction(-0.1, 0.0)
    with pytest.raises(ValueError):
        PolarAction(float("nan"), 0.0)
    with pytest.raises(ValueError):
        AgentConfig(turn_deg=0)  # turn and step sizes are validated where they are configured
