"""``POST /v1/sessions/{id}/step``: one decision on a robot's frame.

The step's parts (``rgb``, ``depth``, ``meta``) are checked before anything is decoded; the
CPU-bound work (decoding, perceiving, deciding) runs in a worker thread, at most
``limits.max_concurrent_steps`` at once (:class:`~compassnav.serve.state.StepGate`). A
step queues up to ``limits.queue_wait_s`` for a slot (then 503 with ``Retry-After``); one
that runs past ``limits.step_timeout_s`` closes its session (504: its state may have
advanced); an unanswering model endpoint is a 502 the robot may retry.
"""

from __future__ import annotations

import base64
import logging
import threading
import time

import anyio
from fastapi import APIRouter, Request
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException

from compassnav.policy.openai import EndpointUnavailable
from compassnav.serve.errors import ApiError, parse_json
from compassnav.serve.images import ImageError, decode_depth, decode_rgb, encode_rgb
from compassnav.serve.schema import Pose3, StepReply
from compassnav.serve.session import NavSession, SessionBusy, SessionNotFound, StepResult
from compassnav.serve.state import ServerState, State
from compassnav.sim.types import Pose

log = logging.getLogger("compassnav.serve")

SLOT_POLL_S = 0.005
"""How often a queued step looks for a free slot (a step takes tens of milliseconds)."""

META_MAX_BYTES = 64 * 1024
"""The step's ``meta`` part is a few dozen bytes of JSON; more is refused."""
STEP_PARTS = {"rgb", "depth", "meta"}

router = APIRouter()


@router.post("/v1/sessions/{session_id}/step")
async def step(session_id: str, request: Request, state: State):
    limits, gate = state.cfg.limits, state.gate
    threads = state.running().step_threads
    session = _session(state, session_id)
    rgb_bytes, depth_bytes, meta = await step_parts(request)
    if not await _wait_for_slot(state):
        raise ApiError(503, "saturated", f"{gate.limit} steps are being computed; retry",
                       {"Retry-After": str(limits.retry_after_s)})

    cancelled = threading.Event()  # set with the 504: the abandoned thread stops at its next stage

    def work() -> StepResult:
        try:
            size = (session.camera.width, session.camera.image_height)
            rgb = decode_rgb(rgb_bytes, size, limits.max_image_pixels)
            depth = decode_depth(depth_bytes, size, limits.max_image_pixels)
            return session.step(rgb, depth, Pose(*meta.pose), cancelled)
        finally:
            gate.leave()

    try:
        with anyio.fail_after(limits.step_timeout_s):
            result = await anyio.to_thread.run_sync(work, abandon_on_cancel=True, limiter=threads)
    except TimeoutError:
        cancelled.set()
        _drop(state, session_id)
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
    return step_reply(result, meta.return_image)


async def _wait_for_slot(state: ServerState) -> bool:
    deadline = time.monotonic() + state.cfg.limits.queue_wait_s
    while not state.gate.enter():
        if time.monotonic() >= deadline:
            return False
        await anyio.sleep(SLOT_POLL_S)
    return True


def _session(state: ServerState, session_id: str) -> NavSession:
    try:
        return state.store.get(session_id)
    except SessionNotFound:
        raise ApiError(404, "unknown_session", f"no session {session_id!r} (closed or expired)") from None


def _drop(state: ServerState, session_id: str) -> None:
    try:
        state.store.remove(session_id, wait=False)  # its abandoned step may still wait on a model
    except SessionNotFound:
        pass  # already expired or closed by its client: nothing left to drop


async def step_parts(request: Request) -> tuple[bytes, bytes, Pose3]:
    """The step's rgb and depth bytes and its parsed meta, each checked for size and shape."""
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
        return parts["rgb"], parts["depth"], parse_json(raw, Pose3, "meta")
    finally:
        await form.close()


def step_reply(result: StepResult, return_image: bool) -> StepReply:
    """The wire form of one decision (the overlay image only when asked for)."""
    d = result.decision
    c = d.choice
    return StepReply(
        step=result.step, stop=c.stop, candidate_id=c.candidate_id,
        action={"r": c.action.r, "theta": c.action.theta}, primitives=result.primitives,
        response=c.response or "", stop_response=d.stop_answer.text, invalid=d.invalid,
        default_arrows=d.default_arrows,
        candidates=[{"id": k.id, "r": k.r, "theta": k.theta} for k in d.nav.candidates],
        image_png=base64.b64encode(encode_rgb(d.nav.image, "PNG")).decode() if return_image else None)
