"""The navigation server's HTTP API (FastAPI): sessions, steps, health and metrics.

``create_app`` builds one app from a :class:`~compassnav.serve.config.ServeConfig`: its
shared :class:`~compassnav.serve.state.ServerState` on ``app.state.server``, the routes
(:mod:`compassnav.serve.routes`), the error contract (:mod:`compassnav.serve.errors`), the
body limit and the auth + metrics guard. Every error a client can cause is a JSON
``{"error": {"code", "message"}}`` with a 4xx status (503 with ``Retry-After`` when
saturated, 504 when a step ran out of time, 502 with ``Retry-After`` when the policy's
model endpoint gives no answer), never a traceback; anything else is a logged 500. Bodies
beyond ``limits.max_body_bytes`` are cut off while they arrive (413), images are checked
before they are decoded, and nothing a client sends is unpickled or used as a path. The
CPU-bound work of a step runs in a worker thread, at most ``limits.max_concurrent_steps``
at once.
"""

from __future__ import annotations

import hmac
import tempfile
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import anyio
from fastapi import FastAPI, Request
from fastapi.responses import Response

from compassnav.serve.agents import Agents
from compassnav.serve.config import ServeConfig
from compassnav.serve.errors import error_response, install_error_handlers
from compassnav.serve.limits import BodySizeLimit
from compassnav.serve.metrics import ServerMetrics
from compassnav.serve.routes import health_router, sessions_router, steps_router
from compassnav.serve.session import SessionStore
from compassnav.serve.state import Resources, ServerState, StepGate

ORACLE_NEEDS_SIM = ("the oracle policy and stop need the ground truth of a simulator: start the server with "
                    "oracle_sim (beside the simulator it serves), never for a real robot")
UNGUARDED_PATH = "/healthz"
"""The one route without auth (a load balancer's probe)."""


def create_app(cfg: ServeConfig, token: str | None = None, cache_dir: Path | None = None) -> FastAPI:
    """The server app. ``token``: required as ``Authorization: Bearer <token>`` on every
    route but ``/healthz`` (None: no auth, for loopback only; the CLI enforces that)."""
    if cfg.needs_simulator() and not cfg.oracle_sim:
        raise ValueError(ORACLE_NEEDS_SIM)
    limits = cfg.limits
    state = ServerState(cfg, ServerMetrics(), SessionStore(limits.max_sessions, limits.session_ttl_s),
                        StepGate(limits.max_concurrent_steps),
                        f"Bearer {token}".encode() if token else None)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        async with _running(state, cache_dir):
            yield

    app = FastAPI(title="compassnav navigation server", lifespan=lifespan, docs_url=None, redoc_url=None)
    app.state.server = state
    # Added first, so innermost (Starlette: the last added is outermost): the body limit's
    # exception is raised and caught in the app's own task. Outside the guard below (a
    # BaseHTTPMiddleware, whose task group wraps it in an ExceptionGroup) a chunked body
    # over the limit was a 500, not a 413.
    app.add_middleware(BodySizeLimit, max_bytes=limits.max_body_bytes)
    app.middleware("http")(guard)
    install_error_handlers(app)
    for router in (health_router, sessions_router, steps_router):
        app.include_router(router)
    return app


@asynccontextmanager
async def _running(state: ServerState, cache_dir: Path | None) -> AsyncIterator[None]:
    """Open the server's :class:`Resources` for the lifespan; close them and every session after."""
    cfg = state.cfg
    tmp = tempfile.TemporaryDirectory(prefix="compassnav-serve-") if cache_dir is None else None
    agents = Agents(cfg, state.metrics, Path(tmp.name) if tmp else cache_dir)
    oracle = None
    if cfg.oracle_sim:
        from compassnav.serve.oracle import SimOracle  # noqa: PLC0415

        oracle = SimOracle(cfg)
    state.resources = Resources(agents, oracle, anyio.CapacityLimiter(cfg.limits.max_concurrent_steps))
    try:
        yield
    finally:
        state.resources = None
        state.store.close()
        agents.close()
        if oracle is not None:
            oracle.close()
        if tmp is not None:
            tmp.cleanup()


async def guard(request: Request, call_next) -> Response:
    """Check the bearer token (in constant time) and count every request, refused or not."""
    state: ServerState = request.app.state.server
    t0 = time.perf_counter()
    expected = state.expected_auth
    if expected is not None and request.url.path != UNGUARDED_PATH:
        given = request.headers.get("authorization", "").encode()
        if not hmac.compare_digest(given, expected):
            response = error_response(401, "unauthorized", "missing or wrong bearer token",
                                      {"WWW-Authenticate": "Bearer"})
            _count(state, request, response, t0)
            return response
    response = await call_next(request)
    _count(state, request, response, t0)
    return response


def _count(state: ServerState, request: Request, response: Response, t0: float) -> None:
    metrics = state.metrics
    route = request.scope.get("route")
    path = getattr(route, "path", "unmatched")
    metrics.requests.labels(path, str(response.status_code)).inc()
    metrics.latency.labels(path).observe(time.perf_counter() - t0)
    if response.status_code >= 400:
        metrics.errors.labels(str(response.status_code)).inc()
