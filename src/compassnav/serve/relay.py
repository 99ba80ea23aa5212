"""The relay: the paper's middle machine (Appendix, real-world deployment) between the
robot and the GPU server.

One loop iteration is one decision: wait for a fresh frame and pose -> send them to the
server -> STOP ends the run; otherwise the action's primitives are executed on the robot
by the odometry-closed :class:`~compassnav.serve.motion.MotionController`, the camera is
given ``settle_s`` to settle, and the loop repeats with a frame taken after that.

Safety: the robot gets a zero velocity whenever the relay is not actively driving it
(waiting for a frame or the server, after an action), at once when odometry goes stale
during an action, and on any error, Ctrl-C or exit (the ``finally`` below).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from compassnav.decision.choice import choice_name
from compassnav.serve.client import ServerClient, ServerError, Session, StepReply
from compassnav.serve.motion import MotionController, MotionPlan, Phase
from compassnav.serve.relay_config import RelayConfig
from compassnav.serve.robot import Frame, Odom, Robot

log = logging.getLogger(__name__)

STALE = "stale"
"""An action's outcome when odometry went stale during it (beside the motion phases)."""


class RelayError(RuntimeError):
    """The relay could not go on (no fresh sensor data in time)."""


@dataclass(frozen=True)
class Decision:
    """One decision as the relay saw it: the server's reply and how its motion ended."""

    reply: StepReply
    pose: tuple[float, float, float]
    motion: str  # a Phase value (done / blocked / timeout) or STALE; "" for a STOP


@dataclass
class RelayResult:
    """How a run ended: ``"stop"`` (the server said STOP) or ``"max_decisions"``."""

    reason: str
    session: Session
    decisions: list[Decision] = field(default_factory=list)


class Relay:
    """Drives ``robot`` with ``client``'s decisions. ``clock`` / ``sleep`` are injectable for
    tests; both default to real monotonic time. :meth:`execute` and :meth:`wait_for_sensors`
    need no server (``client`` None): one action on a robot, or its sensors' freshness."""

    def __init__(self, robot: Robot, client: ServerClient | None, config: RelayConfig | None = None,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep) -> None:
        self.robot = robot
        self.client = client
        self.config = config if config is not None else RelayConfig()
        self._clock = clock
        self._sleep = sleep
        self._period = 1.0 / self.config.control_rate_hz
        self.motion = MotionController(self.config.motion)

    def run(self, instruction: str | None = None, goal: str | None = None,
            oracle_episode: dict[str, Any] | None = None,
            on_decision: Callable[[Decision], None] | None = None, goal_image: bytes | None = None) -> RelayResult:
        """One navigation task from the robot's current pose until STOP or ``max_decisions``
        (``goal_image``: an IIN task's goal photo, JPEG or PNG bytes)."""
        cfg = self.config
        if self.client is None:
            raise ValueError("Relay.run needs a ServerClient")
        self.robot.stop()
        try:
            first, _ = self.wait_for_sensors(since=-math.inf, wait_s=cfg.connect_wait_s)
            session = self.client.create_session(cfg.task, instruction=instruction, goal=goal,
                                                 camera=self._camera(first), goal_image=goal_image,
                                                 oracle_episode=oracle_episode)
            log.info("session %s: goal %r", session.session_id, session.goal)
            try:
                result = self._loop(session, on_decision)
            finally:
                self._close(session)
        except BaseException:  # an error or Ctrl-C: stop the robot first, then let it propagate
            self.robot.stop()
            self.robot.finish("error")
            raise
        self.robot.stop()
        self.robot.finish(result.reason)
        return result

    # -- the loop --------------------------------------------------------------------------
    def _loop(self, session: Session, on_decision: Callable[[Decision], None] | None) -> RelayResult:
        cfg = self.config
        result = RelayResult("max_decisions", session)
        settled = -math.inf
        for _ in range(cfg.max_decisions):
            frame, odom = self.wait_for_sensors(since=settled)
            pose = (odom.pose.x, odom.pose.y, odom.pose.yaw)
            reply = self.client.step(session.session_id, frame.rgb, frame.depth, pose, cfg.server.rgb_format)
            if reply.stop:
                decision = Decision(reply, pose, "")
            else:
                plan = self._clamped(MotionPlan.from_primitives(reply.primitives, session.turn_deg,
                                                                session.forward_step), session)
                decision = Decision(reply, pose, self.execute(plan))
            result.decisions.append(decision)
            log.info("step %d: %s (r %.2f m, theta %.1f deg) %s", reply.step, choice_name(reply.candidate_id),
                     reply.r, math.degrees(reply.theta), "STOP" if reply.stop else decision.motion)
            if on_decision is not None:
                on_decision(decision)
            if reply.stop:
                result.reason = "stop"
                return result
            self._sleep(cfg.settle_s)
            settled = self._clock()
        return result

    def _clamped(self, plan: MotionPlan, session: Session) -> MotionPlan:
        """``plan`` with its move cut to the longest the server offers (and the relay's own
        cap): a reply of r = 1000 m drove 8.9 m, until the action's timeout."""
        limit = min(self.config.max_move_m, session.max_move_m or math.inf)
        if plan.distance <= limit:
            return plan
        log.warning("the server commanded a %.2f m move; driving its maximum, %.2f m", plan.distance, limit)
        return MotionPlan(plan.turn, limit)

    def execute(self, plan: MotionPlan) -> str:
        """Run ``plan`` to a final phase; the robot is stopped on return."""
        cfg = self.config
        odom = self._fresh_odom()
        if odom is None:
            return STALE
        self.motion.start(plan, odom.pose, self._clock())
        try:
            while not self.motion.phase.final:
                self._sleep(self._period)
                odom = self._fresh_odom()
                if odom is None:
                    log.warning("odometry older than %.2f s during an action: safety stop", cfg.odom_max_age_s)
                    return STALE
                cmd = self.motion.update(odom.pose, self._clock())
                self.robot.send_velocity(cmd.linear, cmd.angular)
            if self.motion.phase != Phase.DONE:
                log.warning("action ended %s (%.2f left): the next decision is asked from here",
                            self.motion.phase.value, self.motion.remaining)
            return self.motion.phase.value
        finally:
            self.robot.stop()

    # -- sensors ---------------------------------------------------------------------------
    def _fresh_odom(self) -> Odom | None:
        odom = self.robot.latest_odom()
        if odom is None or self._clock() - odom.stamp > self.config.odom_max_age_s:
            return None
        return odom

    def wait_for_sensors(self, since: float, wait_s: float | None = None) -> tuple[Frame, Odom]:
        """The latest frame taken after ``since`` and a fresh pose; the robot stays stopped
        while waiting. RelayError after ``wait_s`` (default ``sensor_wait_s``)."""
        cfg = self.config
        wait_s = cfg.sensor_wait_s if wait_s is None else wait_s
        deadline = self._clock() + wait_s
        self.robot.request_frame()
        while True:
            now = self._clock()
            frame, odom = self.robot.latest_frame(), self._fresh_odom()
            if (frame is not None and odom is not None and frame.stamp >= since
                    and now - frame.stamp <= cfg.frame_max_age_s):
                return frame, odom
            if now > deadline:
                raise RelayError(self._missing(frame, odom, since, now, wait_s))
            self.robot.stop()
            self._sleep(self._period)

    def _missing(self, frame: Frame | None, odom: Odom | None, since: float, now: float, wait_s: float) -> str:
        cfg = self.config
        what = []
        if frame is None:
            what.append("no camera frame received")
        elif frame.stamp < since or now - frame.stamp > cfg.frame_max_age_s:
            what.append(f"no camera frame newer than {cfg.frame_max_age_s:.2f} s after the last action")
        if odom is None:
            what.append(f"no odometry newer than {cfg.odom_max_age_s:.2f} s")
        return f"waited {wait_s:.1f} s for the robot: " + "; ".join(what)

    def _camera(self, frame: Frame) -> dict[str, Any]:
        height, width = frame.rgb.shape[:2]
        info = self.config.camera.model_dump(exclude_none=True)
        return {"width": int(width), "height": int(height), **info}

    def _close(self, session: Session) -> None:
        try:
            self.client.close_session(session.session_id)
        except ServerError as exc:  # the run's own outcome matters more than a failed goodbye
            log.warning("closing session %s failed: %s", session.session_id, exc)
