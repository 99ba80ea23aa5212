"""The shapes of the server's replies, as the client checks them before anyone acts on one.

The relay drives a robot from these replies: a reply of the wrong shape (a proxy's page, a
server of another version, a bug) must stop the robot with one line naming what is wrong,
never a ``KeyError`` from deep inside the loop. Extra keys are allowed (newer servers add
some); the keys the relay reads must be there with the right types.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError


class _Reply(BaseModel):
    model_config = ConfigDict(extra="allow", allow_inf_nan=False)


class AgentReply(_Reply):
    turn_deg: float = Field(gt=0)
    forward_step: float = Field(gt=0)
    max_move_m: float | None = Field(None, gt=0, description="the longest move the server commands (newer servers)")


class SessionReply(_Reply):
    session_id: str = Field(min_length=1)
    goal: str
    camera: dict[str, Any]
    agent: AgentReply
    expires_in_s: float = Field(gt=0)
    episode_id: str | None = None


class ActionReply(_Reply):
    r: float = Field(ge=0)
    theta: float


class StepReply(_Reply):
    step: int = Field(ge=0)
    stop: bool
    candidate_id: int
    action: ActionReply
    primitives: list[str]
    response: str = ""
    invalid: bool = False


class ReplyShapeError(ValueError):
    """A reply that is not what the API promises (the message names the first bad field)."""


def check_reply(model: type[_Reply], data: Any, what: str) -> _Reply:
    """``data`` validated as ``model``; :class:`ReplyShapeError` naming the field otherwise."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "<body>"
        raise ReplyShapeError(f"{what}: the server's reply is not a {model.__name__} ({where}: {first['msg']})") from None
