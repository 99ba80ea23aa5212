"""What the server's routes share, passed explicitly: one :class:`ServerState` on ``app.state``.

The state a request may read is built by :func:`~compassnav.serve.app.create_app` (config,
metrics, the session store, the step gate, the expected token); what must be opened and
closed with the server (the policies' agents, the simulator oracle, the step threads) is
its :class:`Resources`, set by the app's lifespan. Routes get it with
``state: State`` (``Annotated[ServerState, Depends(server_state)]``).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Annotated

import anyio
from fastapi import Depends, Request

from compassnav.serve.agents import Agents
from compassnav.serve.config import ServeConfig
from compassnav.serve.metrics import ServerMetrics
from compassnav.serve.oracle import SimOracle
from compassnav.serve.session import SessionStore


class StepGate:
    """At most ``limit`` steps computing at once; a thread that outlives its request's
    timeout keeps its slot until it really ends."""

    def __init__(self, limit: int) -> None:
        self.limit, self.busy = limit, 0
        self._lock = threading.Lock()

    def enter(self) -> bool:
        with self._lock:
            if self.busy >= self.limit:
                return False
            self.busy += 1
            return True

    def leave(self) -> None:
        with self._lock:
            self.busy -= 1


@dataclass(frozen=True)
class Resources:
    """What the lifespan opens and closes with the server."""

    agents: Agents
    oracle: SimOracle | None  # the simulator beside the server (``oracle_sim``), else None
    # the step threads' own limiter, one token per slot of the gate: never anyio's default
    # (40 threads shared with every other to_thread call), which capped the steps running
    # at once at 40 whatever max_concurrent_steps said, and where a step that timed out
    # while waiting for a thread never ran, so never gave its slot of the gate back
    step_threads: anyio.CapacityLimiter


@dataclass
class ServerState:
    """One server's shared state (``app.state.server``)."""

    cfg: ServeConfig
    metrics: ServerMetrics
    store: SessionStore
    gate: StepGate
    expected_auth: bytes | None  # the Authorization header every route but /healthz needs (None: no auth)
    resources: Resources | None = None  # set while the lifespan runs

    def running(self) -> Resources:
        """The lifespan's resources (a request outside it is a server bug, not a client's)."""
        if self.resources is None:
            raise RuntimeError("the server's lifespan is not running (serve the app, or use it as a context)")
        return self.resources


def server_state(request: Request) -> ServerState:
    """The state of the app serving ``request`` (a FastAPI dependency)."""
    return request.app.state.server


State = Annotated[ServerState, Depends(server_state)]
"""A route's ``state`` parameter: the app's :class:`ServerState`, injected by FastAPI."""
