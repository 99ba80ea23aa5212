"""The relay's robot as a ROS 2 node: camera, aligned depth and odometry in, ``/cmd_vel`` out.

:class:`RosRobot` implements :class:`~compassnav.serve.robot.Robot`. It subscribes an RGB
``sensor_msgs/Image`` (rgb8 / bgr8) or ``sensor_msgs/CompressedImage``, an aligned depth
``sensor_msgs/Image`` (32FC1 metres or 16UC1 millimetres) and ``nav_msgs/Odometry``, and
publishes ``geometry_msgs/Twist``. It spins its own executor in a background thread, in
its own rclpy context (so a simulated robot can share the process in tests). When
navigation ends it publishes the reason (``stop``, ``max_decisions``, ``error``) as a
latched ``std_msgs/String`` on ``status_topic``.

Its own watchdog is the last line of safety, independent of the relay's loop: whenever
the last command was non-zero and no new command came within ``cmd_timeout_s`` (the relay
hung) or odometry is older than ``odom_max_age_s``, it publishes a zero Twist. Every
command is clipped to ``max_linear`` / ``max_angular`` before it is published.
"""

from __future__ import annotations

import logging
import threading
import time

import cv2
import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import String

from compassnav.serve.relay_config import RosBridgeConfig
from compassnav.serve.robot import Frame, Odom
from compassnav.serve.ros.convert import (
    compressed_to_rgb,
    image_to_depth,
    image_to_rgb,
    odometry_pose,
)

log = logging.getLogger(__name__)

CMD_QUEUE_DEPTH = 10
"""Twist publisher history: commands are not worth queueing beyond a few."""
REFUSAL_LOG_PERIOD_S = 5.0
"""An unusable stream is reported at most this often (not at its 30 Hz)."""
STATUS_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
"""The end-of-navigation status is latched, so a node that subscribes late still hears it."""
STATUS_DELIVERY_S = 3.0
"""How long :meth:`RosRobot.finish` waits for a listener of the status to match and to
acknowledge it: a latched message lives only as long as its publisher, and the relay
usually exits right after finishing (with nobody listening, it waits this long once)."""
STATUS_POLL_S = 0.02


def _clip(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))


class RosRobot:
    """A :class:`~compassnav.serve.robot.Robot` over ROS 2 topics. ``ros_args`` are rclpy
    command-line arguments (``["--ros-args", "-p", "odom_topic:=/odom2"]``). Call
    :meth:`close` (or use it as a context manager) to stop it and leave ROS."""

    def __init__(self, config: RosBridgeConfig | None = None, ros_args: list[str] | None = None) -> None:
        cfg = config if config is not None else RosBridgeConfig()
        self._context = rclpy.Context()
        rclpy.init(args=ros_args, context=self._context)
        self.node = Node(cfg.node_name, context=self._context)
        self.config = self._with_parameters(cfg)
        cfg = self.config
        self._lock = threading.Lock()
        self._rgb: tuple[np.ndarray, float] | None = None
        self._depth: tuple[np.ndarray, float] | None = None
        self._odom: Odom | None = None
        self._last_cmd = (0.0, 0.0)
        self._last_cmd_at = -np.inf
        rgb_type = CompressedImage if cfg.rgb_compressed else Image
        self.node.create_subscription(rgb_type, cfg.rgb_topic, self._on_rgb, qos_profile_sensor_data)
        self.node.create_subscription(Image, cfg.depth_topic, self._on_depth, qos_profile_sensor_data)
        self.node.create_subscription(Odometry, cfg.odom_topic, self._on_odom, qos_profile_sensor_data)
        self._pub = self.node.create_publisher(Twist, cfg.cmd_vel_topic, CMD_QUEUE_DEPTH)
        self._status = self.node.create_publisher(String, cfg.status_topic, STATUS_QOS)
        self.node.create_timer(1.0 / cfg.watchdog_rate_hz, self._watchdog)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, name="ros-bridge", daemon=True)
        self._thread.start()

    # -- Robot -----------------------------------------------------------------------------
    def latest_frame(self) -> Frame | None:
        """The latest RGB with the latest depth (resized to it if the sizes differ); its
        stamp is the older of the two receipts, so a stalled depth stream reads as stale."""
        with self._lock:
            rgb, depth = self._rgb, self._depth
        if rgb is None or depth is None:
            return None
        d = depth[0]
        if d.shape != rgb[0].shape[:2]:
            d = cv2.resize(d, (rgb[0].shape[1], rgb[0].shape[0]), interpolation=cv2.INTER_NEAREST)
        return Frame(rgb[0], d, min(rgb[1], depth[1]))

    def latest_odom(self) -> Odom | None:
        with self._lock:
            return self._odom

    def request_frame(self) -> None:
        """Nothing to do: the camera streams."""

    def send_velocity(self, linear: float, angular: float) -> None:
        self._publish(_clip(linear, self.config.max_linear), _clip(angular, self.config.max_angular))

    def stop(self) -> None:
        self._publish(0.0, 0.0)

    def finish(self, reason: str) -> None:
        """Publish ``reason`` on the status topic (latched: a late subscriber hears it)."""
        self.node.get_logger().info(f"navigation ended: {reason}")
        self._status.publish(String(data=reason))
        deadline = time.monotonic() + STATUS_DELIVERY_S
        while self._status.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(STATUS_POLL_S)
        left = max(0.0, deadline - time.monotonic())
        self._status.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))

    # -- lifecycle -------------------------------------------------------------------------
    def close(self) -> None:
        """A last zero Twist, then the executor, the node and the context are shut down."""
        if not self._context.ok():
            return
        self.stop()
        self._executor.shutdown()
        self._thread.join()
        self.node.destroy_node()
        self._context.try_shutdown()

    def __enter__(self) -> RosRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- callbacks -------------------------------------------------------------------------
    def _on_rgb(self, msg: Image | CompressedImage) -> None:
        try:
            rgb = compressed_to_rgb(msg) if isinstance(msg, CompressedImage) else image_to_rgb(msg)
        except ValueError as exc:  # an unusable message: said loudly, and the frame goes stale
            self._refuse("rgb", exc)
            return
        with self._lock:
            self._rgb = (rgb, time.monotonic())

    def _on_depth(self, msg: Image) -> None:
        try:
            depth = image_to_depth(msg)
        except ValueError as exc:
            self._refuse("depth", exc)
            return
        with self._lock:
            self._depth = (depth, time.monotonic())

    def _refuse(self, what: str, exc: ValueError) -> None:
        self.node.get_logger().error(f"{what} message refused: {exc}", throttle_duration_sec=REFUSAL_LOG_PERIOD_S)

    def _on_odom(self, msg: Odometry) -> None:
        odom = Odom(odometry_pose(msg), time.monotonic())
        with self._lock:
            self._odom = odom

    def _watchdog(self) -> None:
        """Zero Twist when a non-zero command went unrenewed or odometry went stale."""
        cfg = self.config
        now = time.monotonic()
        with self._lock:
            moving = self._last_cmd != (0.0, 0.0)
            odom = self._odom
        if not moving:
            return
        stale_odom = odom is None or now - odom.stamp > cfg.odom_max_age_s
        if stale_odom or now - self._last_cmd_at > cfg.cmd_timeout_s:
            why = "odometry stale" if stale_odom else "no command renewal"
            self.node.get_logger().warning(f"safety stop: {why}")
            self.stop()

    # -- internals -------------------------------------------------------------------------
    def _publish(self, linear: float, angular: float) -> None:
        msg = Twist()
        msg.linear.x = float(linear)
        msg.angular.z = float(angular)
        with self._lock:
            self._last_cmd = (msg.linear.x, msg.angular.z)
            self._last_cmd_at = time.monotonic()
        self._pub.publish(msg)

    def _with_parameters(self, cfg: RosBridgeConfig) -> RosBridgeConfig:
        """``cfg`` with each field declared as a ROS parameter (its value the default), so
        ``--ros-args -p`` and parameter files override it; the result is validated again."""
        values = {}
        for name, value in cfg.model_dump().items():
            if name == "node_name":
                continue
            values[name] = self.node.declare_parameter(name, value).value
        return RosBridgeConfig.model_validate({**cfg.model_dump(), **values})
