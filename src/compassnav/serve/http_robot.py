"""A robot without ROS, speaking plain HTTP to the relay (the relay listens; the robot calls).

The interface is closed-loop and robot-driven: the robot polls, the relay answers with what
to do now. All bodies are JSON except the frame upload.

- ``POST /odom`` JSON ``{"pose": [x, y, yaw]}`` (odometry frame, metres / radians CCW),
  at the control rate (10-50 Hz). Reply ``{"linear": m/s, "angular": rad/s, "want_frame":
  bool, "done": bool, "reason": str | null}``: apply the velocity until the next reply;
  when ``want_frame`` send a frame taken from now on; when ``done`` stop and end
  (``reason``: ``stop`` = the goal is reached, ``max_decisions``, ``error``).
  **Stop the base yourself when a reply does not come** within a few control periods:
  the relay cannot stop a robot it cannot reach.
- ``POST /frame`` multipart: ``rgb`` (JPEG or PNG), ``depth`` (16-bit PNG, millimetres,
  0 = no return, same size), ``meta`` (JSON ``{"pose": [x, y, yaw]}``, the pose the frame
  was taken at, optional). Reply ``{"ok": true}``; a bad part is a 400 with the reason.
- ``GET /healthz`` -> ``{"status": "ok"}``.

Frames and poses are stamped with the relay's clock when they arrive, as ROS ones are.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any

import numpy as np
from fastapi import FastAPI, File, Form, HTTPException, UploadFile
from pydantic import BaseModel, Field

from compassnav.serve.images import decode_depth, decode_rgb
from compassnav.serve.relay_config import HttpRobotConfig
from compassnav.serve.robot import Frame, Odom
from compassnav.sim.types import Pose

STARTUP_TIMEOUT_S = 10.0
"""Longest wait for the listening socket to open."""
POLL_S = 0.01


class OdomTick(BaseModel):
    pose: list[float] = Field(min_length=3, max_length=3, description="[x, y, yaw] in the odometry frame")


class Instruction(BaseModel):
    linear: float
    angular: float
    want_frame: bool
    done: bool
    reason: str | None


class HttpRobot:
    """A :class:`~compassnav.serve.robot.Robot` whose robot is an HTTP client. :meth:`start`
    opens the listening socket (a uvicorn server on a background thread); :attr:`port`
    is the bound port."""

    def __init__(self, config: HttpRobotConfig | None = None) -> None:
        self.config = config if config is not None else HttpRobotConfig()
        self._lock = threading.Lock()
        self._frame: Frame | None = None
        self._odom: Odom | None = None
        self._cmd = (0.0, 0.0)
        self._want_frame = False
        self._done: str | None = None
        self._told_done = threading.Event()  # a reply with done=True went out
        self.app = self._build_app()
        self._server: Any = None
        self._thread: threading.Thread | None = None
        self.port = self.config.port

    # -- Robot -----------------------------------------------------------------------------
    def latest_frame(self) -> Frame | None:
        with self._lock:
            return self._frame

    def latest_odom(self) -> Odom | None:
        with self._lock:
            return self._odom

    def request_frame(self) -> None:
        with self._lock:
            self._want_frame = True

    def send_velocity(self, linear: float, angular: float) -> None:
        with self._lock:
            self._cmd = (float(linear), float(angular))

    def stop(self) -> None:
        self.send_velocity(0.0, 0.0)

    @property
    def command(self) -> tuple[float, float]:
        """The velocity in force: what the next ``/odom`` reply carries."""
        with self._lock:
            return self._cmd

    def finish(self, reason: str) -> None:
        with self._lock:
            self._cmd = (0.0, 0.0)
            self._done = reason

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> HttpRobot:
        import uvicorn

        if self._server is not None:
            raise RuntimeError("HttpRobot.start: already listening")
        cfg = self.config
        self._server = uvicorn.Server(uvicorn.Config(self.app, host=cfg.host, port=cfg.port, log_level="warning"))
        self._thread = threading.Thread(target=self._server.run, name="http-robot", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise OSError(f"the relay could not listen on {cfg.host}:{cfg.port} for the robot")
            time.sleep(POLL_S)
        self.port = self._server.servers[0].sockets[0].getsockname()[1]
        return self

    def close(self) -> None:
        """Stop listening; if navigation ended, first give the robot ``close_grace_s`` to
        poll once more and hear it (else it would only see the connection drop)."""
        if self._done is not None:
            self._told_done.wait(self.config.close_grace_s)
        if self._server is not None:
            self._server.should_exit = True
            self._thread.join()
            self._server = None

    def __enter__(self) -> HttpRobot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the HTTP interface ----------------------------------------------------------------
    def _build_app(self) -> FastAPI:
        app = FastAPI(title="compassnav relay: robot interface")

        @app.get("/healthz")
        def healthz() -> dict[str, str]:
            return {"status": "ok"}

        @app.post("/odom")
        def odom(tick: OdomTick) -> Instruction:
            stamped = Odom(Pose(*tick.pose), time.monotonic())
            with self._lock:
                self._odom = stamped
                linear, angular = self._cmd
                if self._done is not None:
                    self._told_done.set()
                return Instruction(linear=linear, angular=angular, want_frame=self._want_frame,
                                   done=self._done is not None, reason=self._done)

        @app.post("/frame")
        def frame(rgb: UploadFile = File(...), depth: UploadFile = File(...),  # noqa: B008
                  meta: str | None = Form(None)) -> dict[str, bool]:
            now = time.monotonic()
            limit = self.config.max_image_pixels
            try:  # ImageError and a bad meta are ValueErrors with a message for the robot
                image = decode_rgb(rgb.file.read(), None, limit)
                depth_m = decode_depth(depth.file.read(), (image.shape[1], image.shape[0]), limit)
                pose = _meta_pose(meta)
            except ValueError as exc:
                raise HTTPException(status_code=400, detail=str(exc)) from exc
            with self._lock:
                self._frame = Frame(image, depth_m, now)
                self._want_frame = False
                if pose is not None:
                    self._odom = Odom(pose, now)
            return {"ok": True}

        return app


def _meta_pose(meta: str | None) -> Pose | None:
    if meta is None:
        return None
    try:
        pose = json.loads(meta).get("pose")
    except (json.JSONDecodeError, AttributeError) as exc:
        raise ValueError(f"meta is not a JSON object: {exc}") from exc
    if pose is None:
        return None
    values = np.asarray(pose, dtype=np.float64)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise ValueError(f"meta pose must be [x, y, yaw] finite numbers, got {pose!r}")
    return Pose(*map(float, values))
