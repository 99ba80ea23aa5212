"""``POST /v1/sessions`` (one robot's navigation task) and ``DELETE /v1/sessions/{id}``.

A session is resolved once, when it is created: its camera (the request's fields over the
server's default), its goal (named, or parsed from an instruction; an oracle episode's own
goal), its IIN goal photo (sent, or rendered by the simulator oracle), and the
:class:`~compassnav.policy.navigator.Navigator` that decides its steps.
"""

from __future__ import annotations

import base64
import binascii
import math

import anyio
import numpy as np
from fastapi import APIRouter, Request
from fastapi.responses import Response
from pydantic import ValidationError

from compassnav.policy.history import History
from compassnav.policy.navigator import Navigator
from compassnav.serve.errors import ApiError, parse_json, validation_message
from compassnav.serve.images import ImageError, decode_rgb
from compassnav.serve.oracle import EpisodeTruth, SimOracle
from compassnav.serve.schema import SessionReply, SessionRequest, goal_from_instruction
from compassnav.serve.session import NavSession, SessionLimit, SessionNotFound
from compassnav.serve.state import ServerState, State

router = APIRouter()


@router.post("/v1/sessions", status_code=201)
async def create_session(request: Request, state: State):
    req = parse_json(await request.body(), SessionRequest)
    return await anyio.to_thread.run_sync(open_session, state, req)


@router.delete("/v1/sessions/{session_id}", status_code=204)
async def close_session(session_id: str, state: State):
    try:
        await anyio.to_thread.run_sync(state.store.remove, session_id)
    except SessionNotFound:
        raise ApiError(404, "unknown_session", f"no session {session_id!r} (closed or expired)") from None
    return Response(status_code=204)


def open_session(state: ServerState, req: SessionRequest) -> SessionReply:
    """Resolve ``req`` into a new session in the store (a worker thread: it may render)."""
    cfg, limits = state.cfg, state.cfg.limits
    res = state.running()
    agents, oracle = res.agents, res.oracle
    default_camera = cfg.sim.camera
    try:
        cam_cfg = req.camera.resolve(default_camera)
    except ValidationError as exc:
        raise ApiError(422, "invalid_request", "camera: " + validation_message(exc)) from None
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
        try:
            truth = oracle.episode(req.oracle_episode.split, req.oracle_episode.index, req.task, req.oracle_episode.id)
        except ValueError as exc:  # an index past the split, a malformed or unknown id, another task's id
            raise ApiError(422, "invalid_request", f"oracle_episode: {exc}") from None
    elif oracle is not None and cfg.needs_simulator():
        raise ApiError(422, "invalid_request", "this server's oracle policy or stop needs an oracle_episode")
    goal = session_goal(state, req, truth)
    goal_rgb = session_goal_image(state, req, truth, oracle)
    store = state.store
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
             "radius": cfg.sim.agent.radius, "max_move_m": longest_move(cfg)}
    return SessionReply(session_id=sid, task=req.task, goal=goal, camera=camera, agent=agent,
                        episode_id=truth.episode.episode_id if truth is not None else None,
                        expires_in_s=limits.session_ttl_s)


def longest_move(cfg) -> float:  # noqa: ANN001 (ServeConfig)
    """The longest straight move this server ever commands (metres, on the forward-step grid
    Algorithm 1 moves on): the APM's r_max, the default arrows, the invalid answer's default
    move and, beside a simulator, the oracle's escape. A relay clamps to it."""
    step = cfg.sim.agent.forward_step
    longest = max(cfg.apm.r_max, cfg.apm.fallback_r, cfg.rules.default_move_m)
    if cfg.oracle_sim:
        longest = max(longest, cfg.greedy.escape_max_forward_steps * step, cfg.apm.r_min)
    return math.ceil(longest / step - 1e-9) * step


def session_goal(state: ServerState, req: SessionRequest, truth: EpisodeTruth | None) -> str:
    """The goal category: the request's ``goal``, or parsed from its instruction; an oracle
    episode's own when the request names none. An oracle episode whose goal is not the one
    asked for is refused: it used to drive to the episode's goal (the TV for "find the toilet")
    and report success."""
    limits = state.cfg.limits
    text = req.goal if req.goal is not None else req.instruction
    if text is None:
        if truth is not None:
            return truth.episode.goal_category
        raise ApiError(422, "invalid_request", "give the goal (e.g. \"chair\") or an instruction "
                       "(e.g. \"find the chair\")")
    if len(text) > limits.max_goal_chars:
        raise ApiError(422, "invalid_request", f"goal / instruction longer than {limits.max_goal_chars} characters")
    try:
        goal = req.goal.strip() if req.goal is not None else goal_from_instruction(text)
    except ValueError as exc:
        raise ApiError(422, "invalid_request", str(exc)) from None
    if truth is not None:
        category = truth.episode.goal_category
        if not names_category(goal, category):
            raise ApiError(422, "invalid_request", f"the goal asked for ({goal!r}) is not this oracle episode's "
                           f"goal ({category!r}): ask for {category!r}, or leave the goal out")
        return category
    return goal


def _words(text: str) -> set[str]:
    return set(text.lower().replace("_", " ").replace("-", " ").split())


def names_category(goal: str, category: str) -> bool:
    """Whether ``goal`` names ``category``: the same words, or some of them ("tv" names
    ``tv_monitor``, "plant" names ``potted_plant``)."""
    asked = _words(goal)
    return bool(asked) and asked <= _words(category)


def session_goal_image(state: ServerState, req: SessionRequest, truth: EpisodeTruth | None,
                       oracle: SimOracle | None) -> np.ndarray | None:
    """An IIN session's goal photo: sent (base64 JPEG or PNG), or an oracle episode's own."""
    if req.task != "iin":
        if req.goal_image is not None:
            raise ApiError(422, "invalid_request", "goal_image is for task iin only")
        return None
    if req.goal_image is None:
        if truth is not None and oracle is not None:
            return oracle.goal_image(truth)
        raise ApiError(422, "invalid_request", "an iin session needs goal_image (base64 JPEG or PNG)")
    try:
        data = base64.b64decode(req.goal_image, validate=True)
    except (binascii.Error, ValueError):
        raise ApiError(422, "invalid_request", "goal_image is not valid base64") from None
    try:
        return decode_rgb(data, None, state.cfg.limits.max_image_pixels, what="goal_image")
    except ImageError as exc:
        raise ApiError(422, "bad_image", str(exc)) from None
