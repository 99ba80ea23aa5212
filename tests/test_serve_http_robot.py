"""The plain-HTTP robot interface without the server: a simulated robot posting odometry
and frames to the relay's :class:`HttpRobot`, the relay executing one action through it,
and the interface's refusals."""

from __future__ import annotations

import math
import socket
import threading

import httpx
import numpy as np
import pytest

from compassnav.serve.client import ServerClient, ServerError
from compassnav.serve.http_robot import HttpRobot
from compassnav.serve.http_sim_robot import HttpSimRobot, HttpSimRobotConfig
from compassnav.serve.images import encode_depth, encode_rgb
from compassnav.serve.motion import MotionPlan, Phase
from compassnav.serve.relay import STALE, Relay
from compassnav.serve.relay_config import HttpRobotConfig, RelayConfig
from compassnav.serve.sim_base import SimBase
from compassnav.sim.types import wrap_angle
from serve_helpers import small_sim_config

LINK_WAIT_S = 15.0


@pytest.fixture()
def relay_side():
    with HttpRobot(HttpRobotConfig(port=0)) as robot:
        yield robot


@pytest.fixture(scope="module")
def base():
    b = SimBase(small_sim_config())
    yield b
    b.close()


def test_the_relay_drives_a_simulated_http_robot(relay_side: HttpRobot, base: SimBase) -> None:
    sim_robot = HttpSimRobot(base, HttpSimRobotConfig(relay_url=f"http://127.0.0.1:{relay_side.port}"))
    outcome: dict[str, str] = {}
    thread = threading.Thread(target=lambda: outcome.setdefault("reason", sim_robot.run()), daemon=True)
    thread.start()
    try:
        relay = Relay(relay_side, client=None, config=RelayConfig())  # no server: one action, executed directly
        frame, odom = relay.wait_for_sensors(since=-math.inf)  # asks for a frame: the robot renders one
        assert sim_robot.frames_sent == 1
        np.testing.assert_array_equal(frame.rgb, base.render().rgb)  # PNG: lossless
        start = odom.pose
        plan = MotionPlan.from_primitives(["turn_right", "move_forward"], 30.0, 0.25)
        result = relay.execute(plan)
        end = base.pose
        assert abs(wrap_angle(end.yaw - (start.yaw + plan.turn))) < math.radians(5.0)
        assert result in (Phase.DONE.value, Phase.BLOCKED.value)
        if result == Phase.DONE.value:
            assert math.hypot(end.x - start.x, end.y - start.y) == pytest.approx(plan.distance, abs=0.06)
        relay_side.finish("stop")
        thread.join(LINK_WAIT_S)
        assert outcome == {"reason": "stop"}
    finally:
        sim_robot.halt()
        thread.join(LINK_WAIT_S)


def test_a_frame_with_mismatched_parts_is_refused(relay_side: HttpRobot) -> None:
    rgb = np.zeros((20, 30, 3), np.uint8)
    depth = np.ones((10, 30), np.float32)
    files = {"rgb": ("rgb.png", encode_rgb(rgb, "PNG"), "image/png"),
             "depth": ("depth.png", encode_depth(depth), "image/png")}
    resp = httpx.post(f"http://127.0.0.1:{relay_side.port}/frame", files=files)
    assert resp.status_code == 400 and "depth is 30x10" in resp.text
    files["depth"] = ("depth.png", encode_rgb(rgb, "PNG"), "image/png")  # 8-bit colour, not 16-bit depth
    resp = httpx.post(f"http://127.0.0.1:{relay_side.port}/frame", files=files)
    assert resp.status_code == 400 and "16-bit" in resp.text
    assert relay_side.latest_frame() is None


def test_odometry_ticks_get_the_command_in_force(relay_side: HttpRobot) -> None:
    url = f"http://127.0.0.1:{relay_side.port}/odom"
    relay_side.send_velocity(0.2, -0.1)
    reply = httpx.post(url, json={"pose": [1.0, 2.0, 0.5]}).json()
    assert reply == {"linear": 0.2, "angular": -0.1, "want_frame": False, "done": False, "reason": None}
    assert relay_side.latest_odom().pose.to_list() == [1.0, 2.0, 0.5]
    relay_side.request_frame()
    assert httpx.post(url, json={"pose": [1.0, 2.0, 0.5]}).json()["want_frame"] is True
    assert httpx.post(url, json={"pose": [1.0, 2.0]}).status_code == 422


def _drive(relay_side: HttpRobot, base: SimBase) -> tuple[HttpSimRobot, threading.Thread, dict[str, str]]:
    robot = HttpSimRobot(base, HttpSimRobotConfig(relay_url=f"http://127.0.0.1:{relay_side.port}"))
    outcome: dict[str, str] = {}
    thread = threading.Thread(target=lambda: outcome.setdefault("reason", robot.run()), daemon=True)
    thread.start()
    return robot, thread, outcome


def test_odometry_going_stale_during_an_action_stops_it(relay_side: HttpRobot, base: SimBase) -> None:
    robot, thread, _ = _drive(relay_side, base)
    try:
        relay = Relay(relay_side, client=None, config=RelayConfig(odom_max_age_s=0.3))
        relay.wait_for_sensors(since=-math.inf)
        threading.Timer(0.5, robot.halt).start()  # the robot goes silent mid-action
        assert relay.execute(MotionPlan(0.0, 5.0)) == STALE
        assert relay_side.command == (0.0, 0.0)
    finally:
        robot.halt()
        thread.join(LINK_WAIT_S)


def test_an_unreachable_server_ends_the_run_and_tells_the_robot(relay_side: HttpRobot, base: SimBase) -> None:
    robot, thread, outcome = _drive(relay_side, base)
    with socket.socket() as s:  # a port nobody listens on: connection refused, for real
        s.bind(("127.0.0.1", 0))
        dead = f"http://127.0.0.1:{s.getsockname()[1]}"
    try:
        with ServerClient(dead, timeout_s=2.0) as client, pytest.raises(ServerError, match="ConnectError"):
            Relay(relay_side, client, RelayConfig()).run(instruction="find the chair")
        thread.join(LINK_WAIT_S)
        assert outcome == {"reason": "error"}
    finally:
        robot.halt()
        thread.join(LINK_WAIT_S)


class _MisbehavingServer:
    """A real HTTP server on 127.0.0.1 that answers the API with replies of the wrong shape."""

    def __init__(self, session_reply: dict, step_reply: dict) -> None:
        import json
        from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802
                self.rfile.read(int(self.headers.get("Content-Length", 0)))
                body = json.dumps(step_reply if self.path.endswith("/step") else session_reply).encode()
                self.send_response(200 if self.path.endswith("/step") else 201)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def do_DELETE(self) -> None:  # noqa: N802
                self.send_response(204)
                self.end_headers()

            def log_message(self, *args) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


GOOD_SESSION = {"session_id": "s1", "goal": "chair", "camera": {}, "expires_in_s": 60.0,
                "agent": {"turn_deg": 30.0, "forward_step": 0.25}}


@pytest.mark.parametrize(("session_reply", "step_reply", "message"), [
    ({k: v for k, v in GOOD_SESSION.items() if k != "agent"}, {}, r"not a SessionReply \(agent: Field required"),
    (GOOD_SESSION, {"step": 0, "stop": False, "candidate_id": 1, "primitives": []}, r"not a StepReply \(action: "),
    (GOOD_SESSION, {"step": 0, "stop": False, "candidate_id": 1, "primitives": [],
                    "action": {"r": "far", "theta": 0.0}}, r"not a StepReply \(action\.r: "),
])
def test_a_reply_of_the_wrong_shape_stops_the_robot_in_one_line(relay_side: HttpRobot, base: SimBase,
                                                                 session_reply: dict, step_reply: dict,
                                                                 message: str) -> None:
    """The relay trusted the server's replies: ``KeyError: 'agent'`` / ``'action'``."""
    robot, thread, outcome = _drive(relay_side, base)
    server = _MisbehavingServer(session_reply, step_reply)
    try:
        with ServerClient(server.url, timeout_s=5.0) as client, pytest.raises(ServerError, match=message):
            Relay(relay_side, client, RelayConfig()).run(instruction="find the chair")
        assert relay_side.command == (0.0, 0.0)
        thread.join(LINK_WAIT_S)
        assert outcome == {"reason": "error"}
    finally:
        server.close()
        robot.halt()
        thread.join(LINK_WAIT_S)


def test_a_move_longer_than_the_server_offers_is_clamped(relay_side: HttpRobot, base: SimBase) -> None:
    """A reply of r = 1000 m (4000 move_forward primitives) drove 8.9 m, until the action's
    timeout: the relay drives at most the longest move the session offered."""
    robot, thread, outcome = _drive(relay_side, base)
    session = {**GOOD_SESSION, "agent": {**GOOD_SESSION["agent"], "max_move_m": 1.0}}
    step = {"step": 0, "stop": False, "candidate_id": 1, "action": {"r": 1000.0, "theta": 0.0},
            "primitives": ["move_forward"] * 4000}
    server = _MisbehavingServer(session, step)
    try:
        start = base.pose
        with ServerClient(server.url, timeout_s=5.0) as client:
            result = Relay(relay_side, client, RelayConfig(max_decisions=1)).run(instruction="find the chair")
        moved = math.hypot(base.pose.x - start.x, base.pose.y - start.y)
        assert result.decisions[0].motion in (Phase.DONE.value, Phase.BLOCKED.value)
        assert moved <= 1.0 + 0.06, moved
        thread.join(LINK_WAIT_S)
    finally:
        server.close()
        robot.halt()
        thread.join(LINK_WAIT_S)
