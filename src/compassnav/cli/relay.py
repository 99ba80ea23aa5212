"""`compassnav relay` (the robot-side relay between a robot and the navigation server) and
`compassnav sim-robot` (a simulated robot for it to drive, over ROS 2 or plain HTTP)."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, fail, load_sim_config, user_errors
from compassnav.config import ConfigError, load_config

ROBOTS = ("ros", "http")
RELAY_FAILED = 1
"""Exit status when the server or the robot failed the run (bad input stays 2)."""
POLL_S = 0.1


def _robot_kind(robot: str) -> str:
    if robot not in ROBOTS:
        fail(f"unknown robot {robot!r}; expected one of {', '.join(ROBOTS)}")
    return robot


SPLIT_INDEX = re.compile(r"^(train|val|test):(\d+)$")
EPISODE_ID = re.compile(r"^[^:\s]+:(objectnav|iin):\d+:\d+$")


def _oracle_episode(value: str | None) -> dict | None:
    """``--oracle-episode``: SPLIT:INDEX, or an episode id (SCENE:TASK:SEED:J)."""
    if value is None:
        return None
    m = SPLIT_INDEX.match(value)
    if m:
        return {"split": m.group(1), "index": int(m.group(2))}
    if EPISODE_ID.match(value):
        return {"id": value}
    fail(f"--oracle-episode {value!r}: expected SPLIT:INDEX (e.g. val:0) or an episode id (SCENE:TASK:SEED:J)")


@user_errors
def relay(
    server: str | None = typer.Option(None, help="the navigation server's URL (default: the config's server.url)"),
    instruction: str | None = typer.Option(None, help='the task in words, e.g. "find the chair"'),
    goal: str | None = typer.Option(None, help="the goal category (default: the server reads it from --instruction)"),
    goal_image: Path | None = typer.Option(None, help="IIN (--set task=iin): the goal photo, JPEG or PNG"),  # noqa: B008
    robot: str = typer.Option("ros", help="ros (a ROS 2 node) or http (a plain HTTP robot calls the relay)"),
    token: str | None = typer.Option(None, envvar="COMPASSNAV_TOKEN", help="the server's bearer token"),
    port: int | None = typer.Option(None, help="http robot: the port the relay listens on (default: http.port)"),
    oracle_episode: str | None = typer.Option(None, help="SPLIT:INDEX: a simulator episode (numbered as eval run, "
                                              "decide and sim-robot number them), for a server run with --policy "
                                              "oracle beside the simulator (tests, demos)"),
    ros_arg: list[str] = typer.Option([], "--ros-arg", help="an rclpy argument after --ros-args (repeatable), "  # noqa: B006
                                      "e.g. --ros-arg -p --ros-arg odom_topic:=/wheel/odom"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object per decision and one at the end"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Drive a robot with the server's decisions until it says STOP (Ctrl-C stops the robot).
    The --config file and --set keys are the relay's (server.*, motion.*, ros.*, http.*,
    settle_s, ...; see compassnav.serve.relay_config)."""
    from compassnav.serve.client import ServerClient, ServerError
    from compassnav.serve.relay import Decision, Relay, RelayError
    from compassnav.serve.relay_config import RelayConfig

    kind = _robot_kind(robot)
    if instruction is None and goal is None:
        fail("give --instruction (e.g. \"find the chair\") or --goal")
    photo = goal_image.read_bytes() if goal_image is not None else None
    episode_ref = _oracle_episode(oracle_episode)
    try:
        cfg = load_config(RelayConfig, config, override)
    except ConfigError as exc:
        fail(str(exc))
    if server is not None:
        cfg.server.url = server
    if token is not None:
        cfg.server.token = token
    if port is not None:
        cfg.http.port = port

    from compassnav.decision.choice import choice_name

    def show(d: Decision) -> None:
        r = d.reply
        if json_out:
            typer.echo(json.dumps({"step": r.step, "stop": r.stop, "candidate_id": r.candidate_id, "r": r.r,
                                   "theta": r.theta, "primitives": r.primitives, "pose": list(d.pose),
                                   "motion": d.motion, "invalid": r.invalid}))
        elif r.stop:
            typer.echo(f"step {r.step}: STOP")
        else:
            typer.echo(f"step {r.step}: {choice_name(r.candidate_id)} (r {r.r:.2f} m, theta {r.theta:+.2f} rad) "
                       f"{d.motion}")

    s = cfg.server
    with ServerClient.from_config(s) as client, _robot(kind, cfg, ros_arg) as bot:
        if kind == "http":
            typer.echo(f"waiting for the robot on http://{cfg.http.host}:{bot.port}", err=True)
        try:
            result = Relay(bot, client, cfg).run(instruction, goal, episode_ref, show, photo)
        except (ServerError, RelayError) as exc:
            fail(str(exc), code=RELAY_FAILED)
    summary = {"reason": result.reason, "goal": result.session.goal, "decisions": len(result.decisions),
               "episode_id": result.session.episode_id}
    where = f" (episode {result.session.episode_id})" if result.session.episode_id else ""
    typer.echo(json.dumps(summary) if json_out else
               f"ended: {result.reason} after {len(result.decisions)} decisions{where}")


def _robot(kind: str, cfg, ros_args: list[str]):  # noqa: ANN001, ANN202 (RelayConfig -> a Robot context manager)
    """The robot link, as a context manager that starts it on entry and closes it on exit."""
    if kind == "ros":
        from compassnav.serve.ros.bridge import RosRobot

        return RosRobot(cfg.ros, ["--ros-args", *ros_args] if ros_args else None)
    from compassnav.serve.http_robot import HttpRobot

    return HttpRobot(cfg.http)


@user_errors
def sim_robot(
    robot: str = typer.Option("ros", help="ros (publish on ROS 2 topics) or http (call a relay's robot interface)"),
    relay_url: str = typer.Option("http://127.0.0.1:8765", help="http: the relay's robot interface"),
    split: str = typer.Option("val", help="scene split of the episode"),
    episode: str = typer.Option("0", help="episode index of the split or an episode id (as compassnav decide "
                                "--episode; numbered as eval run numbers them)"),
    seed: int = typer.Option(0, min=0, help="episode sampling seed"),
    camera_rate_hz: float = typer.Option(5.0, min=0.1, help="ros: RGB-D frames per second"),
    duration: float | None = typer.Option(None, min=0.0, help="ros: end after this many seconds "
                                          "(default: when the relay reports the end, or Ctrl-C)"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """A simulated robot on the embedded simulator (one episode). Prints the episode as JSON,
    then, at the end, the distance to the goal and whether it is within the success distance.
    --config / --set are the simulator's (e.g. --set camera.res_factor=6 for fast CPU renders)."""
    kind = _robot_kind(robot)
    sim_config = load_sim_config(config, override)
    if kind == "http":
        _sim_robot_http(relay_url, split, episode, seed, sim_config)
        return
    from compassnav.serve.ros.sim_robot import SimRobot, SimRobotConfig

    cfg = SimRobotConfig(split=split, episode=episode, seed=seed, camera_rate_hz=camera_rate_hz)
    with SimRobot(cfg, sim_config) as node:
        typer.echo(json.dumps({"episode": node.base.info()}))
        deadline = None if duration is None else time.monotonic() + duration
        reason = "duration"
        try:
            while not node.finished.wait(POLL_S):
                if deadline is not None and time.monotonic() > deadline:
                    break
            else:
                reason = node.finish_reason or "finished"
        finally:
            _summary(node.base, reason)


def _sim_robot_http(relay_url: str, split: str, episode: str, seed: int, sim_config) -> None:  # noqa: ANN001
    from compassnav.serve.http_sim_robot import HttpSimRobot, HttpSimRobotConfig, RobotLinkError
    from compassnav.serve.sim_base import SimBase

    base = SimBase(sim_config, split, episode, seed)
    try:
        typer.echo(json.dumps({"episode": base.info()}))
        reason = "error"
        try:
            reason = HttpSimRobot(base, HttpSimRobotConfig(relay_url=relay_url)).run()
        except RobotLinkError as exc:
            fail(str(exc), code=RELAY_FAILED)
        finally:
            _summary(base, reason)
    finally:
        base.close()


def _summary(base, reason: str) -> None:  # noqa: ANN001 (SimBase)
    d = base.goal_distance()
    typer.echo(json.dumps({"episode_id": base.episode.episode_id, "reason": reason, "goal_distance": round(d, 4),
                           "success": base.success,
                           "pose": [round(v, 4) for v in base.pose.to_list()], "collisions": base.collisions}))
