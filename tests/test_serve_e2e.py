"""End to end on loopback, all real: the navigation server (``compassnav serve`` with the
oracle policy and stop beside its simulator, a uvicorn process), the relay (``compassnav
relay``, a process) and a simulated robot on the same episode, over ROS 2 (DDS on
localhost) or over the relay's plain-HTTP robot interface. The robot must stop within
the success distance of the goal in most episodes."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading

import httpx
import pytest

from serve_helpers import TEST_RES_FACTOR, isolate_ros, small_sim_config, wait_until

pytestmark = pytest.mark.slow

SERVER_START_S = 90.0
EPISODE_S = 150.0
"""One episode's bound: a few decisions of a few seconds each, on 2 busy cores."""
EPISODES = (0, 1, 2)
MIN_SUCCESSES = 2
SPLIT = "val"
FAST_MOTION = [  # the simulated base is ideal: drive it briskly so the test stays short
    "motion.max_linear=0.8", "motion.max_angular=2.0", "motion.max_linear_accel=2.0",
    "motion.max_angular_accel=4.0", "ros.max_linear=1.0", "ros.max_angular=2.5", "settle_s=0.1",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "compassnav.cli.main", *args]


def _sets(values: list[str]) -> list[str]:
    return [arg for v in values for arg in ("--set", v)]


@pytest.fixture(scope="module")
def server_url():
    isolate_ros()
    port = _free_port()
    cmd = _cli("serve", "--policy", "oracle", "--stop", "oracle", "--oracle-sim", "--host", "127.0.0.1",
               "--port", str(port), "--log-level", "warning", "--set", f"sim.camera.res_factor={TEST_RES_FACTOR}")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}"

    def healthy() -> bool:
        if proc.poll() is not None:
            raise AssertionError(f"the server exited {proc.returncode}:\n{proc.stdout.read()}")
        try:
            return httpx.get(f"{url}/healthz", timeout=1.0).status_code == httpx.codes.OK
        except httpx.HTTPError:
            return False

    try:
        wait_until(healthy, SERVER_START_S, "the server's /healthz")
        yield url
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def _relay(server_url: str, episode: int, goal: str, robot: str, extra: list[str]) -> subprocess.Popen:
    cmd = _cli("relay", "--server", server_url, "--instruction", f"find the {goal.replace('_', ' ')}",
               "--goal", goal, "--robot", robot, "--oracle-episode", f"{SPLIT}:{episode}", "--json",
               *extra, *_sets(FAST_MOTION))
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))


def _finished(proc: subprocess.Popen) -> dict:
    try:
        out, err = proc.communicate(timeout=EPISODE_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"the relay did not finish within {EPISODE_S:.0f} s:\n{out}\n{err}") from None
    assert proc.returncode == 0, f"relay exit {proc.returncode}:\n{out}\n{err}"
    return json.loads(out.strip().splitlines()[-1])


def test_the_relay_drives_the_simulated_ros_robot_to_the_goal(server_url: str) -> None:
    from compassnav.serve.ros.sim_robot import SimRobot, SimRobotConfig

    outcomes = []
    for episode in EPISODES:
        cfg = SimRobotConfig(split=SPLIT, episode=episode, camera_rate_hz=10.0)
        with SimRobot(cfg, small_sim_config()) as robot:
            summary = _finished(_relay(server_url, episode, robot.base.episode.goal_category, "ros", []))
            wait_until(robot.finished.is_set, 10.0, "the relay's status on /compassnav/status")
            outcomes.append((summary["reason"], robot.finish_reason, robot.base.goal_distance(),
                             robot.base.sim.success_distance))
    successes = [reason == "stop" and status == "stop" and d < sd for reason, status, d, sd in outcomes]
    assert sum(successes) >= MIN_SUCCESSES, outcomes


def test_the_relay_drives_a_simulated_http_robot_to_the_goal(server_url: str) -> None:
    from compassnav.serve.http_sim_robot import HttpSimRobot, HttpSimRobotConfig
    from compassnav.serve.sim_base import SimBase

    episode = EPISODES[0]
    base = SimBase(small_sim_config(), SPLIT, episode)
    try:
        relay = _relay(server_url, episode, base.episode.goal_category, "http", ["--port", "0"])
        url = _robot_interface(relay)
        robot = HttpSimRobot(base, HttpSimRobotConfig(relay_url=url, max_run_s=EPISODE_S))
        reason: dict[str, str] = {}
        thread = threading.Thread(target=lambda: reason.setdefault("robot", robot.run()), daemon=True)
        thread.start()
        summary = _finished(relay)
        thread.join(30.0)
        assert summary["reason"] == "stop" and reason == {"robot": "stop"}
        assert base.goal_distance() < base.sim.success_distance
    finally:
        base.close()


def _robot_interface(relay: subprocess.Popen) -> str:
    """The URL the relay prints when it listens for the robot (it picked a free port)."""
    line = relay.stderr.readline()
    assert "waiting for the robot on " in line, line
    return line.split("waiting for the robot on ", 1)[1].strip()
