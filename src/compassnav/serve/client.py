"""A client of the navigation server's HTTP API (``/v1/sessions``, ``/healthz``).

The relay (the paper's middle machine) talks to the GPU server through this: one session
per navigation task, one ``step`` per decision (an RGB frame + aligned depth + the pose ->
the chosen action and its primitives). A JSON error from the server
(``{"error": {"code", "message"}}``) becomes a :class:`ServerError` carrying the server's
own message; a saturated server (503) is retried with backoff, honouring ``Retry-After``.

Frames go on the wire in the server's own format (:mod:`compassnav.serve.images`).
"""

from __future__ import annotations

import base64
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import httpx
import numpy as np

from compassnav.serve import replies
from compassnav.serve.images import encode_depth, encode_rgb
from compassnav.serve.relay_config import ServerConfig

API = "/v1"
RETRY_STATUS = 503
"""The status a saturated server answers; the request is retried."""


class ServerError(RuntimeError):
    """The server refused a request or could not be reached. ``status`` is the HTTP status
    (None when no answer came), ``code`` the server's error code."""

    def __init__(self, message: str, status: int | None = None, code: str | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.code = code


@dataclass(frozen=True)
class Session:
    """A created navigation session: what the server resolved from the request."""

    session_id: str
    goal: str
    camera: dict[str, Any]
    turn_deg: float
    forward_step: float
    expires_in_s: float
    max_move_m: float | None = None  # the longest move the server says it commands (None: an older server)
    episode_id: str | None = None  # an oracle session's simulator episode


@dataclass(frozen=True)
class StepReply:
    """One decision. ``primitives`` is Algorithm 1's expansion of ``action`` (empty on stop)."""

    step: int
    stop: bool
    candidate_id: int
    r: float
    theta: float
    primitives: list[str]
    response: str
    invalid: bool
    raw: dict[str, Any]


class ServerClient:
    """The server's HTTP API. ``token`` is sent as ``Authorization: Bearer``; ``timeout_s``
    bounds each request (a decision on a 7B model takes seconds: keep it generous);
    503 is retried up to ``retries`` times, ``backoff_s`` doubling (or as Retry-After says).
    A setting left None takes its :class:`~compassnav.serve.relay_config.ServerConfig`
    default (one place for them; :meth:`from_config` takes a whole config).
    ``transport`` is httpx's (tests of the error handling pass a ``MockTransport``)."""

    def __init__(self, base_url: str, token: str | None = None, timeout_s: float | None = None,
                 retries: int | None = None, backoff_s: float | None = None,
                 sleep: Callable[[float], None] = time.sleep, transport: httpx.BaseTransport | None = None) -> None:
        given = {"timeout_s": timeout_s, "retries": retries, "backoff_s": backoff_s}
        self.config = ServerConfig(url=base_url, token=token, **{k: v for k, v in given.items() if v is not None})
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = httpx.Client(base_url=base_url.rstrip("/"), headers=headers, timeout=self.config.timeout_s,
                                  transport=transport)
        self.retries = self.config.retries
        self.backoff_s = self.config.backoff_s
        self._sleep = sleep

    @classmethod
    def from_config(cls, cfg: ServerConfig, sleep: Callable[[float], None] = time.sleep,
                    transport: httpx.BaseTransport | None = None) -> ServerClient:
        """The client of the server ``cfg`` names, with its timeout, retries, backoff and frame format."""
        client = cls(cfg.url, cfg.token, cfg.timeout_s, cfg.retries, cfg.backoff_s, sleep, transport)
        client.config = cfg
        return client

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> ServerClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the API ---------------------------------------------------------------------------
    def health(self) -> dict[str, Any]:
        """``GET /healthz``: the server's status object (raises unless 200)."""
        return self._request("GET", "/healthz").json()

    def create_session(self, task: str = "objectnav", *, instruction: str | None = None, goal: str | None = None,
                       camera: dict[str, Any] | None = None, goal_image: bytes | None = None,
                       oracle_episode: dict[str, Any] | None = None) -> Session:
        """``POST /v1/sessions``. The server derives the goal from ``instruction`` unless
        ``goal`` names it; ``camera`` fields left out take the server's defaults."""
        body: dict[str, Any] = {"task": task}
        optional = {"instruction": instruction, "goal": goal, "camera": camera, "oracle_episode": oracle_episode}
        body.update({k: v for k, v in optional.items() if v is not None})
        if goal_image is not None:
            body["goal_image"] = base64.b64encode(goal_image).decode("ascii")
        path = f"{API}/sessions"
        data = self._checked(replies.SessionReply, self._request("POST", path, json=body), f"POST {path}")
        return Session(data.session_id, data.goal, data.camera, data.agent.turn_deg, data.agent.forward_step,
                       data.expires_in_s, data.agent.max_move_m, data.episode_id)

    def step(self, session_id: str, rgb: np.ndarray, depth_m: np.ndarray, pose: tuple[float, float, float],
             rgb_format: str | None = None) -> StepReply:
        """``POST /v1/sessions/{id}/step`` with the frame, its depth (metres) and the pose; the
        frame goes as ``rgb_format`` (None: the config's, JPEG by default as the authors)."""
        rgb_format = rgb_format if rgb_format is not None else self.config.rgb_format
        files = {
            "rgb": (f"rgb.{rgb_format}", encode_rgb(rgb, rgb_format.upper()), f"image/{rgb_format}"),
            "depth": ("depth.png", encode_depth(depth_m), "image/png"),
        }
        meta = {"meta": json.dumps({"pose": [float(v) for v in pose], "return_image": False})}  # a form field
        path = f"{API}/sessions/{session_id}/step"
        resp = self._request("POST", path, files=files, data=meta)
        data = self._checked(replies.StepReply, resp, f"POST {path}")
        return StepReply(data.step, data.stop, data.candidate_id, data.action.r, data.action.theta,
                         list(data.primitives), data.response, data.invalid, resp.json())

    def close_session(self, session_id: str) -> None:
        """``DELETE /v1/sessions/{id}``; an already expired session (404) is not an error."""
        try:
            self._request("DELETE", f"{API}/sessions/{session_id}")
        except ServerError as exc:
            if exc.status != httpx.codes.NOT_FOUND:
                raise

    # -- internals -------------------------------------------------------------------------
    @staticmethod
    def _checked(model: type, resp: httpx.Response, what: str):
        """The reply's JSON validated as ``model``; a :class:`ServerError` otherwise, so the
        relay stops the robot with one line instead of a ``KeyError``."""
        try:
            data = resp.json()
        except ValueError:
            raise ServerError(f"{what}: the server's reply is not JSON ({resp.text[:80]!r})",
                              status=resp.status_code) from None
        try:
            return replies.check_reply(model, data, what)
        except replies.ReplyShapeError as exc:
            raise ServerError(str(exc), status=resp.status_code) from None

    def _request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        delay = self.backoff_s
        for attempt in range(self.retries + 1):
            try:
                resp = self._http.request(method, path, **kwargs)
            except httpx.HTTPError as exc:  # connection refused, timeout, ...: no answer at all
                raise ServerError(f"{method} {self._http.base_url}{path}: {type(exc).__name__}: {exc}") from exc
            if resp.status_code == RETRY_STATUS and attempt < self.retries:
                self._sleep(_retry_after(resp, delay))
                delay *= 2.0
                continue
            if resp.is_error:
                raise _error(method, path, resp)
            return resp
        raise AssertionError("unreachable: the last attempt returns or raises")


def _retry_after(resp: httpx.Response, default: float) -> float:
    value = resp.headers.get("Retry-After", "")
    try:
        return max(0.0, float(value))
    except ValueError:
        return default


def _error(method: str, path: str, resp: httpx.Response) -> ServerError:
    """The server's JSON error as an exception; a non-JSON body is quoted (shortened)."""
    code, message = None, resp.text[:200]
    try:
        err = resp.json().get("error", {})
        code, message = err.get("code"), err.get("message", message)
    except (ValueError, AttributeError):
        pass  # not the server's JSON error shape: keep the raw text
    return ServerError(f"{method} {path}: HTTP {resp.status_code} {code or ''}: {message}".replace("  ", " "),
                       status=resp.status_code, code=code)
