"""A simulated robot that speaks the relay's plain-HTTP robot interface
(:mod:`compassnav.serve.http_robot`): the reference client of that interface, and what its
end-to-end test drives. The body is a :class:`~compassnav.serve.sim_base.SimBase`.

Each control tick: integrate the velocity in force over the elapsed time, POST the new
pose to ``/odom``, take the reply's velocity; when the reply wants a frame, render one and
POST it to ``/frame``; when it says done, stop. No reply (the relay is gone) stops the
base: :class:`RobotLinkError`.
"""

from __future__ import annotations

import json
import threading
import time

import httpx
from pydantic import Field

from compassnav.config import StrictModel
from compassnav.serve.images import encode_depth, encode_rgb
from compassnav.serve.sim_base import SimBase


class HttpSimRobotConfig(StrictModel):
    relay_url: str = Field("http://127.0.0.1:8765", description="the relay's robot interface")
    control_rate_hz: float = Field(20.0, gt=0.0, le=200.0, description="odometry posts per second")
    timeout_s: float = Field(2.0, gt=0.0, description="longest wait for the relay's reply; then the base "
                             "stops and the run ends with an error, s")
    max_run_s: float = Field(600.0, gt=0.0, description="the run ends with an error after this long, s")
    rgb_format: str = Field("png", pattern="^(jpeg|png)$", description="frame encoding (PNG: lossless)")


class RobotLinkError(RuntimeError):
    """The relay stopped answering, or refused what the robot sent."""


class HttpSimRobot:
    """Runs :attr:`base` against a relay until it says done; :meth:`run` returns the reason."""

    def __init__(self, base: SimBase, config: HttpSimRobotConfig | None = None) -> None:
        self.base = base
        self.config = config if config is not None else HttpSimRobotConfig()
        self.frames_sent = 0
        self._halt = threading.Event()

    def halt(self) -> None:
        """Ask :meth:`run` (on another thread) to stop at its next tick."""
        self._halt.set()

    def run(self) -> str:
        cfg = self.config
        period = 1.0 / cfg.control_rate_hz
        linear = angular = 0.0
        start = last = time.monotonic()
        with httpx.Client(base_url=cfg.relay_url, timeout=cfg.timeout_s) as http:
            while not self._halt.is_set():
                now = time.monotonic()
                if now - start > cfg.max_run_s:
                    raise RobotLinkError(f"the relay did not finish within {cfg.max_run_s:.0f} s")
                pose = self.base.integrate(linear, angular, now - last)
                last = now
                reply = self._post(http, "/odom", json={"pose": pose.to_list()})
                if reply["done"]:
                    return str(reply["reason"])
                linear, angular = float(reply["linear"]), float(reply["angular"])
                if reply["want_frame"]:
                    self._send_frame(http)
                time.sleep(max(0.0, period - (time.monotonic() - now)))
        return "halted"

    def _send_frame(self, http: httpx.Client) -> None:
        obs = self.base.render()
        fmt = self.config.rgb_format
        files = {"rgb": (f"rgb.{fmt}", encode_rgb(obs.rgb, fmt.upper()), f"image/{fmt}"),
                 "depth": ("depth.png", encode_depth(obs.depth), "image/png")}
        self.frames_sent += 1  # counted as it leaves: the relay may hold it before the POST returns
        self._post(http, "/frame", files=files, data={"meta": json.dumps({"pose": self.base.pose.to_list()})})

    def _post(self, http: httpx.Client, path: str, **kwargs: object) -> dict:
        try:
            resp = http.post(path, **kwargs)
        except httpx.HTTPError as exc:
            raise RobotLinkError(f"POST {path}: {type(exc).__name__}: {exc} (the base is stopped)") from exc
        if resp.is_error:
            raise RobotLinkError(f"POST {path}: HTTP {resp.status_code}: {resp.text[:200]}")
        return resp.json()
