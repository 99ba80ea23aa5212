"""A simulated ROS 2 robot on the embedded simulator: what the relay drives in tests and
demos when no real robot is at hand. The body is a :class:`~compassnav.serve.sim_base.SimBase`
(one episode, collision-aware kinematics, RGB-D rendering, the goal oracle); this module
puts it on ROS 2 topics like a differential-drive base with an RGB-D camera:

- ``/cmd_vel`` (``geometry_msgs/Twist``) is integrated at ``physics_rate_hz`` over the
  real elapsed time. A command older than ``cmd_timeout_s`` counts as zero, as on real
  bases.
- ``nav_msgs/Odometry`` at ``odom_rate_hz``, in the **simulator's world frame** (frame
  ``odom``): the pose is the simulator pose, not one starting at zero, so a server running
  the oracle policy on the same episode can annotate candidates with true goal distances.
  A real robot's odometry frame is arbitrary; the server uses poses only relative to each
  other (the explored map).
- ``sensor_msgs/Image`` RGB (``rgb8``) and aligned depth (``32FC1`` z-depth metres, 0 = no
  return) rendered at the current pose at ``camera_rate_hz``.
"""

from __future__ import annotations

import math
import threading
import time

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from pydantic import Field
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_msgs.msg import String

from compassnav.config import StrictModel
from compassnav.serve.ros.bridge import STATUS_QOS
from compassnav.serve.ros.convert import depth_to_image, rgb_to_image, yaw_to_quaternion
from compassnav.serve.sim_base import SimBase
from compassnav.sim.config import SimConfig

QUEUE_DEPTH = 5
"""Publisher history for sensor topics (latest-wins consumers)."""


class SimRobotConfig(StrictModel):
    """The simulated robot: which episode, how often it publishes and integrates, and its
    topics (the :class:`~compassnav.serve.ros.bridge.RosBridgeConfig` defaults)."""

    split: str = Field("val", description="scene split of the episode: train, val or test")
    episode: int | str = Field(0, description="episode index of the split (numbered as eval run numbers them: "
                               "compassnav.sim.episodes.split_episode) or an episode id")
    seed: int = Field(0, ge=0, description="episode sampling seed (compassnav decide's --seed)")
    node_name: str = Field("compassnav_sim_robot", description="the ROS node's name")
    camera_rate_hz: float = Field(5.0, gt=0.0, le=60.0, description="RGB-D frames per second")
    odom_rate_hz: float = Field(30.0, gt=0.0, le=500.0, description="odometry messages per second")
    physics_rate_hz: float = Field(50.0, gt=0.0, le=1000.0, description="/cmd_vel integration steps per second")
    cmd_timeout_s: float = Field(0.5, gt=0.0, description="a Twist older than this counts as zero, s")
    rgb_topic: str = Field("/camera/color/image_raw", description="RGB output")
    depth_topic: str = Field("/camera/aligned_depth_to_color/image_raw", description="depth output (32FC1 m)")
    odom_topic: str = Field("/odom", description="odometry output")
    cmd_vel_topic: str = Field("/cmd_vel", description="velocity input")
    status_topic: str = Field("/compassnav/status", description="the relay's end-of-navigation status (heard, "
                              "so a caller can wait for it: :attr:`SimRobot.finished`)")
    odom_frame: str = Field("odom", description="frame_id of the odometry (the simulator's world frame)")
    base_frame: str = Field("base_link", description="child_frame_id of the odometry")
    camera_frame: str = Field("camera_color_optical_frame", description="frame_id of the images")


class SimRobot:
    """The simulated robot node; :meth:`start` begins publishing, :meth:`close` ends it.
    :attr:`base` is the simulated body (pose, goal distance, episode info)."""

    def __init__(self, config: SimRobotConfig | None = None, sim_config: SimConfig | None = None) -> None:
        self.config = cfg = config if config is not None else SimRobotConfig()
        self.base = SimBase(sim_config, cfg.split, cfg.episode, cfg.seed)
        self._lock = threading.Lock()
        self._cmd = (0.0, 0.0)
        self._cmd_at = -math.inf
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self.node = Node(cfg.node_name, context=self._context)
        self._rgb_pub = self.node.create_publisher(Image, cfg.rgb_topic, QUEUE_DEPTH)
        self._depth_pub = self.node.create_publisher(Image, cfg.depth_topic, QUEUE_DEPTH)
        self._odom_pub = self.node.create_publisher(Odometry, cfg.odom_topic, QUEUE_DEPTH)
        self.node.create_subscription(Twist, cfg.cmd_vel_topic, self._on_cmd, QUEUE_DEPTH)
        self.node.create_subscription(String, cfg.status_topic, self._on_status, STATUS_QOS)
        self.finished = threading.Event()  # set when the relay says navigation ended
        self.finish_reason: str | None = None
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._running = threading.Event()
        self._threads: list[threading.Thread] = []

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> SimRobot:
        self._running.set()
        self._threads = [threading.Thread(target=self._executor.spin, name="sim-robot-ros", daemon=True),
                         threading.Thread(target=self._world, name="sim-robot-world", daemon=True)]
        for t in self._threads:
            t.start()
        return self

    def close(self) -> None:
        self._running.clear()
        if self._context.ok():
            self._executor.shutdown()
        for t in self._threads:
            t.join()
        self._threads = []
        self.node.destroy_node()
        self._context.try_shutdown()
        self.base.close()

    def __enter__(self) -> SimRobot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the world loop --------------------------------------------------------------------
    def _on_cmd(self, msg: Twist) -> None:
        with self._lock:
            self._cmd = (float(msg.linear.x), float(msg.angular.z))
            self._cmd_at = time.monotonic()

    def _on_status(self, msg: String) -> None:
        self.finish_reason = msg.data
        self.finished.set()

    def _world(self) -> None:
        """Integrate, publish odometry, render: each when due, on one thread (the renderer
        is used from this thread only)."""
        cfg = self.config
        period = 1.0 / cfg.physics_rate_hz
        last = next_odom = next_frame = time.monotonic()
        while self._running.is_set():
            now = time.monotonic()
            self._integrate(now - last, now)
            last = now
            if now >= next_odom:
                self._publish_odom()
                next_odom = now + 1.0 / cfg.odom_rate_hz
            if now >= next_frame:
                self._publish_frame()
                next_frame = now + 1.0 / cfg.camera_rate_hz
            time.sleep(max(0.0, period - (time.monotonic() - now)))

    def _integrate(self, dt: float, now: float) -> None:
        with self._lock:
            linear, angular = self._cmd if now - self._cmd_at <= self.config.cmd_timeout_s else (0.0, 0.0)
        if linear != 0.0 or angular != 0.0:
            self.base.integrate(linear, angular, dt)

    def _publish_odom(self) -> None:
        cfg = self.config
        pose = self.base.pose
        with self._lock:
            linear, angular = self._cmd
        msg = Odometry()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = cfg.odom_frame
        msg.child_frame_id = cfg.base_frame
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(pose.x), float(pose.y)
        msg.pose.pose.orientation = yaw_to_quaternion(pose.yaw)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = linear, angular
        self._odom_pub.publish(msg)

    def _publish_frame(self) -> None:
        obs = self.base.render()
        stamp = self.node.get_clock().now().to_msg()
        self._rgb_pub.publish(rgb_to_image(obs.rgb, stamp, self.config.camera_frame))
        self._depth_pub.publish(depth_to_image(obs.depth, stamp, self.config.camera_frame))
