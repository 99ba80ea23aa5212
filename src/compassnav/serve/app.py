"""The navigation server's HTTP API (FastAPI): sessions, steps, health and metrics.

``create_app`` builds one app from a :class:`~compassnav.serve.config.ServeConfig`.
Every error a client can cause is a JSON ``{"error": {"code", "message"}}`` with a 4xx
status (503 with ``Retry-After`` when saturated, 504 when a step ran out of time, 502 with
``Retry-After`` when the policy's model endpoint gives no answer), never a traceback;
anything else is a logged 500. Bodies beyond ``limits.max_body_bytes`` are cut
off while they arrive (413), images are checked before they are decoded, and nothing a
client sends is unpickled or used as a path. The CPU-bound work of a step runs in a
worker thread, at most ``limits.max_concurrent_steps`` at once.
"""

from __future__ import annotations

import base64
import binascii
import hmac
import logging
import tempfile
import threading
import time
from contextlib import asynccontextmanager
from pathlib import Path

import anyio
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import ValidationError
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException

from compassnav.policy.history import History
from compassnav.policy.navigator import Navigator
from compassnav.policy.openai import EndpointUnavailable
from compassnav.serve.agents import Agents
from compassnav.serve.config import ServeConfig
from compassnav.serve.images import ImageError, decode_depth, decode_rgb, encode_rgb
from compassnav.serve.limits import BodySizeLimit
from compassnav.serve.metrics import CONTENT_TYPE, ServerMetrics
from compassnav.serve.schema import (
    Pose3,
    SessionReply,
    SessionRequest,
    StepReply,
    goal_from_instruction,
)
from compassnav.serve.session import (
    NavSession,
    SessionBusy,
    SessionLimit,
    SessionNotFound,
    SessionStore,
    StepResult,
)
from compassnav.sim.types import Pose

log = logging.getLogger("compassnav.serve")

ORACLE_NEEDS_SIM = ("the oracle policy and stop need the ground truth of a simulator: start the server with "
                    "oracle_sim (beside the simulator it serves), never for a real robot")

SLOT_POLL_S = 0.005
"""How often a queued step looks for a free slot (a step takes tens of milliseconds)."""

META_MAX_BYTES = 64 * 1024
"""The step's ``meta`` part is a few dozen bytes of JSON; more is refused."""
STEP_PARTS = {"rgb", "depth", "meta"}


class ApiError(Exception):
    def __init__(self, status: int, code: str, message: str, headers: dict[str, str] | None = None) -> None:
        super().__init__(message)
        self.status, self.code, self.message, self.headers = status, code, message, headers or {}


def _error(status: int, code: str, message: str, headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse({"error": {"code": code, "message": message}}, status_code=status, headers=headers)


def _validation_message(exc: ValidationError | RequestValidationError) -> str:
    parts = []
    for e in exc.errors()[:5]:
        where = ".".join(str(x) for x in e.get("loc", ()) if x != "body")
        parts.append(f"{where or 'body'}: {e.get('msg', 'invalid')}")
    return "; ".join(parts)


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


def create_app(cfg: ServeConfig, token: str | None = None, cache_dir: Path | None = None) -> FastAPI:
    """The server app. ``token``: required as ``Authorization: Bearer <token>`` on every
    route but ``/healthz`` (None: no auth, for loopback only; the CLI enforces that)."""
    if cfg.needs_simulator() and not cfg.oracle_sim:
        raise ValueError(ORACLE_NEEDS_SIM)
    metrics = ServerMetrics()
    limits = cfg.limits
    store = SessionStore(limits.max_sessions, limits.session_ttl_s)
    gate = StepGate(limits.max_concurrent_steps)
    default_camera = cfg.sim.camera
    holder: dict[str, object] = {}

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        tmp = tempfile.TemporaryDirectory(prefix="compassnav-serve-") if cache_dir is None else None
        agents = Agents(cfg, metrics, Path(tmp.name) if tmp else cache_dir)
        oracle = None
        if cfg.oracle_sim:
            from compassnav.serve.oracle import SimOracle  # noqa: PLC0415

            oracle = SimOracle(cfg)
        # the step threads' own limiter, one token per slot of the gate: never anyio's default
        # (40 threads shared with every other to_thread call), which capped the steps running
        # at once at 40 whatever max_concurrent_steps said, and where a step that timed out
        # while waiting for a thread never ran, so never gave its slot of the gate back
        holder.update(agents=agents, oracle=oracle, step_threads=anyio.CapacityLimiter(limits.max_concurrent_steps))
        try:
            yield
        finally:
            store.close()
            agents.close()
            if oracle is not None:
                oracle.close()
            if tmp is not None:
                tmp.cleanup()

    app = FastAPI(title="compassnav navigation server", lifespan=lifespan, docs_url=None, redoc_url=None)
    expected = f"Bearer {token}".encode() if token else None
    # Added first, so innermost (Starlette: the last added is outermost): the body limit's
    # exception is raised and caught in the app's own task. Outside the guard below (a
    # BaseHTTPMiddleware, whose task group wraps it in an ExceptionGroup) a chunked body
    # over the limit was a 500, not a 413.
    app.add_middleware(BodySizeLimit, max_bytes=limits.max_body_bytes)

    @app.middleware("http")
    async def guard(request: Request, call_next):
        t0 = time.perf_counter()
        if expected is not None and request.url.path != "/healthz":
            given = request.headers.get("authorization", "").encode()
            if not hmac.compare_digest(given, expected):
                response = _error(401, "unauthorized", "missing or wrong bearer token",
                                  {"WWW-Authenticate": "Bearer"})
                _count(request, response, t0)
                return response
        response = await call_next(request)
        _count(request, response, t0)
        return response

    def _count(request: Request, response: Response, t0: float) -> None:
        route = request.scope.get("route")
        path = getattr(route, "path", "unmatched")
        metrics.requests.labels(path, str(response.status_code)).inc()
        metrics.latency.labels(path).observe(time.perf_counter() - t0)
        if response.status_code >= 400:
            metrics.errors.labels(str(response.status_code)).inc()

    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError):
        return _error(exc.status, exc.code, exc.message, exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError):
        return _error(422, "invalid_request", _validation_message(exc))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        return _error(exc.status_code, "http_error", str(exc.detail))

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception):
        log.exception("internal error on %s %s", request.method, request.url.path)
        return _error(500, "internal", f"internal server error ({type(exc).__name__}); see the server log")

    # -- routes ---------------------------------------------------------------------------
    @app.get("/healthz")
    async def healthz():
        return {"status": "ok", "policy": cfg.policy, "stop": cfg.stop, "sessions": len(store),
                "steps_in_flight": gate.busy}

    @app.get("/metrics")
    async def prometheus():
        metrics.sessions.set(len(store))
        metrics.steps_in_flight.set(gate.busy)
        return Response(metrics.render(), media_type=CONTENT_TYPE)

    @app.post("/v1/sessions", status_code=201)
    async def create_session(request: Request):
        req = _parse_json(await request.body(), SessionRequest)
        return await anyio.to_thread.run_sync(_new_session, req)

    def _new_session(req: SessionRequest) -> SessionReply:
        agents: Agents = holder["agents"]  # type: ignore[assignment]
        oracle = holder["oracle"]
        try:
            cam_cfg = req.camera.resolve(default_camera)
        except ValidationError as exc:
            raise ApiError(422, "invalid_request", "camera: " + _validation_message(exc)) from None
        if cam_cfg.width * cam_cfg.height > limits.max_image_pixels:  # else every step of it would be refused
            raise ApiError(422, "invalid_request", f"camera: {cam_cfg.width}x{cam_cfg.height} is more than the "
                           f"server's {limits.max_image_pixels} pixels per image")
        truth = None
        if req.oracle_episode is not None:
            if oracle is None:
                raise ApiError(422, "invalid_request", "oracle_episode needs a server started beside a simulator "
                               "(oracle_sim)")
            if cam_cfg != default_camera:
                raise ApiError(422, "invalid_request", "an oracle_episode session uses the simulator's camera")
            truth = oracle.episode(req.oracle_episode.split, req.oracle_episode.index, req.task)
        elif oracle is not None and cfg.needs_simulator():
            raise ApiError(422, "invalid_request", "this server's oracle policy or stop needs an oracle_episode")
        goal = _goal(req, truth)
        goal_rgb = _goal_image(req, truth, oracle)
        sid = store.new_id()
        navigator = Navigator(agents.policy(sid), agents.stop(), cfg.rules, History(cfg.history), cam_cfg.camera(),
                              req.task, goal, cfg.apm, goal_rgb,
                              offer_turn_around_always=truth is not None and truth.greedy is not None)
        session = NavSession(sid, navigator, cfg.sim.agent, cfg.explored_map, limits.explored_map_size_m,
                             oracle if truth is not None else None, truth)
        try:
            store.add(session)
        except SessionLimit as exc:
            session.close()
            raise ApiError(503, "too_many_sessions", str(exc), {"Retry-After": str(limits.retry_after_s)}) from None
        camera = {"width": cam_cfg.width, "height": cam_cfg.height, "hfov_deg": cam_cfg.hfov_deg,
                  "height_m": cam_cfg.height_m, "pitch": cam_cfg.pitch_rad}
        agent = {"turn_deg": cfg.sim.agent.turn_deg, "forward_step": cfg.sim.agent.forward_step,
                 "radius": cfg.sim.agent.radius}
        return SessionReply(session_id=sid, task=req.task, goal=goal, camera=camera, agent=agent,
                            expires_in_s=limits.session_ttl_s)

    def _goal(req: SessionRequest, truth) -> str:
        if truth is not None:
            return truth.episode.goal_category
        text = req.goal if req.goal is not None else req.instruction
        if text is None:
            raise ApiError(422, "invalid_request", "give the goal (e.g. \"chair\") or an instruction "
                           "(e.g. \"find the chair\")")
        if len(text) > limits.max_goal_chars:
            raise ApiError(422, "invalid_request", f"goal / instruction longer than {limits.max_goal_chars} characters")
        try:
            return req.goal.strip() if req.goal is not None else goal_from_instruction(text)
        except ValueError as exc:
            raise ApiError(422, "invalid_request", str(exc)) from None

    def _goal_image(req: SessionRequest, truth, oracle):
        if req.task != "iin":
            if req.goal_image is not None:
                raise ApiError(422, "invalid_request", "goal_image is for task iin only")
            return None
        if req.goal_image is None:
            if truth is not None:
                return oracle.goal_image(truth)
            raise ApiError(422, "invalid_request", "an iin session needs goal_image (base64 JPEG or PNG)")
        try:
            data = base64.b64decode(req.goal_image, validate=True)
        except (binascii.Error, ValueError):
            raise ApiError(422, "invalid_request", "goal_image is not valid base64") from None
        try:
            return decode_rgb(data, None, limits.max_image_pixels, what="goal_image")
        except ImageError as exc:
            raise ApiError(422, "bad_image", str(exc)) from None

    @app.delete("/v1/sessions/{session_id}", status_code=204)
    async def close_session(session_id: str):
        try:
            await anyio.to_thread.run_sync(store.remove, session_id)
        except SessionNotFound:
            raise ApiError(404, "unknown_session", f"no session {session_id!r} (closed or expired)") from None
        return Response(status_code=204)

    @app.post("/v1/sessions/{session_id}/step")
    async def step(session_id: str, request: Request):
        session = _session(session_id)
        rgb_bytes, depth_bytes, meta = await _step_parts(request)
        if not await _wait_for_slot():
            raise ApiError(503, "saturated", f"{gate.limit} steps are being computed; retry",
                           {"Retry-After": str(limits.retry_after_s)})

        def work() -> StepResult:
            try:
                size = (session.camera.width, session.camera.image_height)
                rgb = decode_rgb(rgb_bytes, size, limits.max_image_pixels)
                depth = decode_depth(depth_bytes, size, limits.max_image_pixels)
                return session.step(rgb, depth, Pose(*meta.pose))
            finally:
                gate.leave()

        try:
            with anyio.fail_after(limits.step_timeout_s):
                result = await anyio.to_thread.run_sync(work, abandon_on_cancel=True, limiter=holder["step_threads"])
        except TimeoutError:
            _drop(session_id)
            raise ApiError(504, "step_timeout", f"the step took longer than {limits.step_timeout_s} s; the session "
                           "is closed (its state may have advanced): create a new one") from None
        except ImageError as exc:
            raise ApiError(422, "bad_image", str(exc)) from None
        except SessionBusy as exc:
            raise ApiError(409, "session_busy", str(exc)) from None
        except EndpointUnavailable as exc:  # upstream, not this server: a 502, not a 500
            log.warning("step of session %s: %s", session_id, exc.describe())
            raise ApiError(502, "model_refused" if exc.refused else "model_unavailable", exc.describe(),
                           {"Retry-After": str(limits.retry_after_s)}) from None
        return _reply(result, meta.return_image)

    async def _wait_for_slot() -> bool:
        deadline = time.monotonic() + limits.queue_wait_s
        while not gate.enter():
            if time.monotonic() >= deadline:
                return False
            await anyio.sleep(SLOT_POLL_S)
        return True

    def _session(session_id: str) -> NavSession:
        try:
            return store.get(session_id)
        except SessionNotFound:
            raise ApiError(404, "unknown_session", f"no session {session_id!r} (closed or expired)") from None

    def _drop(session_id: str) -> None:
        try:
            store.remove(session_id)
        except SessionNotFound:
            pass  # already expired or closed by its client: nothing left to drop

    async def _step_parts(request: Request):
        ctype = request.headers.get("content-type", "")
        if not ctype.startswith("multipart/form-data"):
            raise ApiError(415, "unsupported_media_type", "send multipart/form-data with parts rgb, depth and meta")
        try:
            # meta may come as a field or as a file part (what requests / httpx send for a
            # (name, bytes, type) tuple): 3 files, so that a file meta is not "too many files"
            form = await request.form(max_files=3, max_fields=1, max_part_size=META_MAX_BYTES)
        except StarletteHTTPException as exc:  # malformed multipart, too many parts
            raise ApiError(400, "bad_multipart", str(exc.detail)) from None
        try:
            names = [k for k, _ in form.multi_items()]
            if set(names) - STEP_PARTS or len(names) != len(set(names)):
                raise ApiError(422, "invalid_request", "a step has the parts rgb, depth and meta, once each; got "
                               + ", ".join(repr(n[:40]) for n in names))
            parts = {}
            for name in ("rgb", "depth"):
                part = form.get(name)
                if not isinstance(part, UploadFile):
                    raise ApiError(422, "invalid_request", f"part {name!r} missing (send it as a file part)")
                parts[name] = await part.read()
            meta_part = form.get("meta")
            if meta_part is None:
                raise ApiError(422, "invalid_request", "part 'meta' missing (JSON with pose [x, y, yaw])")
            raw = await meta_part.read(META_MAX_BYTES + 1) if isinstance(meta_part, UploadFile) else meta_part.encode()
            if len(raw) > META_MAX_BYTES:
                raise ApiError(413, "too_large", f"part 'meta' is larger than {META_MAX_BYTES} bytes")
            return parts["rgb"], parts["depth"], _parse_json(raw, Pose3, "meta")
        finally:
            await form.close()

    def _reply(result: StepResult, return_image: bool) -> StepReply:
        d = result.decision
        c = d.choice
        return StepReply(
            step=result.step, stop=c.stop, candidate_id=c.candidate_id,
            action={"r": c.action.r, "theta": c.action.theta}, primitives=result.primitives,
            response=c.response or "", stop_response=d.stop_answer.text, invalid=d.invalid,
            default_arrows=d.default_arrows,
            candidates=[{"id": k.id, "r": k.r, "theta": k.theta} for k in d.nav.candidates],
            image_png=base64.b64encode(encode_rgb(d.nav.image, "PNG")).decode() if return_image else None)

    return app


def _parse_json(raw: bytes, model, what: str = "body"):
    """``raw`` as ``model`` (pydantic's strict JSON parser: NaN and Infinity are not JSON)."""
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        raise ApiError(422, "invalid_request", f"{what}: {_validation_message(exc)}") from None
