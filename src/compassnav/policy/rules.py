"""The authors' episode rules around the policy (docs/architecture.md, "From the authors' code").

* the Stop Agent protocol: ``two_call`` (their code: a first "stop" replaces the arrows
  with the default arrows for that step, a second consecutive "stop" ends the episode) or
  ``single_call`` (the first "stop" ends it); ``auto`` (default) is ``two_call`` for a model
  Stop Agent and ``single_call`` for the oracle stop: the second call guards against a
  model's false positives, while the ground truth needs no confirmation and the detour the
  default arrows force on it only lowers SPL (benchmarks/README.md, "Evaluation":
  the oracle stop under both protocols);
* the default arrows: four arrows of 1.5 m at +-0.7 x HFOV/2 and +-11.5 deg (VLMNav's
  fallback), numbered left to right, with the turn-around as action 0;
* the turn-around cooldown: action 0 is offered only when 3 or more decisions have passed
  since the last turn-around;
* an invalid answer executes a 0.2 m forward move and is counted;
* ``lenient``: also score episodes that ended by the budget (the authors' code); the paper
  and habitat require STOP (default).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from compassnav.config import StrictModel
from compassnav.decision.actions import (
    TURN_AROUND_ID,
    Candidate,
    PolarAction,
    turn_around_candidate,
)
from compassnav.decision.apm import default_arrow_thetas
from compassnav.decision.config import ActionProposalConfig
from compassnav.sim.types import Pose


class EpisodeRules(StrictModel):
    stop_protocol: Literal["auto", "two_call", "single_call"] = Field(
        "auto", description="two_call (authors' code: two consecutive stop answers end the episode), single_call, "
        "or auto = two_call for a model Stop Agent, single_call for the oracle stop")
    lenient: bool = Field(False, description="also score episodes ended by the budget (authors' code); paper: STOP required")
    turn_around_cooldown: int = Field(
        3, ge=0, le=100, description="decisions after a turn-around before action 0 is offered again (authors: 3)")
    default_move_m: float = Field(0.2, gt=0.0, le=2.0, description="forward move executed on an invalid answer (authors: 0.2 m)")
    max_decisions: int | None = Field(None, ge=1, description="decision cap (None: only the primitive budget ends an episode)")
    concurrent_stop: bool = Field(True, description="ask a model Stop Agent in parallel with the policy (as the authors)")


def single_call(protocol: str, model_stop: bool) -> bool:
    """Whether the first "stop" answer ends the episode."""
    return protocol == "single_call" or (protocol == "auto" and not model_stop)


def default_arrows(pose: Pose, hfov: float, apm: ActionProposalConfig) -> list[Candidate]:
    """Action 0 (turn around) and the four default arrows, ids 1..4 from left to right: the
    APM's own fallback arrows (``apm.fallback_*``, one definition)."""
    out = [turn_around_candidate(pose)]
    for i, theta in enumerate(default_arrow_thetas(hfov, apm), start=1):
        action = PolarAction(apm.fallback_r, float(theta))
        out.append(Candidate(i, action, action.landing(pose), False))
    return out


def offered(candidates: list[Candidate], since_turn_around: int, cooldown: int) -> list[Candidate]:
    """The candidates offered this decision: without action 0 while the cooldown runs (kept
    when it is the only candidate: there is nothing else to do)."""
    if since_turn_around >= cooldown:
        return list(candidates)
    rest = [c for c in candidates if c.id != TURN_AROUND_ID]
    return rest if rest else list(candidates)
