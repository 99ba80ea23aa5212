"""A simulated ROS 2 robot on the embedded simulator: what the relay drives in tests and
demos when no real robot is at hand.

It loads one episode (the same one ``compassnav decide --split S --episode I`` runs: scene
``I`` of split ``S``, one episode sampled with ``seed``), places the robot at its start,
and then behaves like a differential-drive base with an RGB-D camera:

- ``/cmd_vel`` (``geometry_msgs/Twist``) is integrated at ``physics_rate_hz`` over the
  real elapsed time: yaw by ``angular.z``, position by ``linear.x`` through the
  simulator's collision-aware kinematics (it stops or slides at walls, like the
  simulated agent). A command older than ``cmd_timeout_s`` counts as zero, as on real
  bases.
- ``nav_msgs/Odometry`` at ``odom_rate_hz``, in the **simulator's world frame** (frame
  ``odom``): the pose is the simulator pose, not one starting at zero, so a server running
  the oracle policy on the same episode can annotate candidates with true goal distances.
  A real robot's odometry frame is arbitrary; the server uses poses only relative to each
  other (the explored map).
- ``sensor_msgs/Image`` RGB (``rgb8``) and aligned depth (``32FC1`` z-depth metres, 0 = no
  return) rendered at the current pose at ``camera_rate_hz``.

:meth:`SimRobot.goal_distance` is the episode oracle's distance to the goal (min of
geodesic and Euclidean, the success measure), for tests and the CLI's summary.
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

from compassnav.config import StrictModel
from compassnav.rollout import EpisodeRunner
from compassnav.sim.config import SimConfig
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.factory import make_simulator
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Episode, Pose, wrap_angle
from compassnav.serve.ros.convert import depth_to_image, rgb_to_image, yaw_to_quaternion

QUEUE_DEPTH = 5
"""Publisher history for sensor topics (latest-wins consumers)."""


class SimRobotConfig(StrictModel):
    """The simulated robot: which episode, how often it publishes and integrates, and its
    topics (the :class:`~compassnav.serve.ros.bridge.RosBridgeConfig` defaults)."""

    split: str = Field("val", description="scene split of the episode: train, val or test")
    episode: int = Field(0, ge=0, description="episode index: the one episode sampled in scene <index> of the split")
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
    odom_frame: str = Field("odom", description="frame_id of the odometry (the simulator's world frame)")
    base_frame: str = Field("base_link", description="child_frame_id of the odometry")
    camera_frame: str = Field("camera_color_optical_frame", description="frame_id of the images")


def load_episode(sim: Simulator, sim_config: SimConfig, split: str, index: int, seed: int,
                 cache: DistanceFieldCache) -> Episode:
    """The ObjectNav episode ``compassnav decide --split split --episode index --seed seed``
    runs (scene ``index`` of the split, the first episode sampled there); loads its scene."""
    scenes = sim.scenes(split)
    if index >= len(scenes):
        raise ValueError(f"episode {index} is out of range: split {split!r} has {len(scenes)} scenes")
    scene_id = scenes[index]
    sim.load_scene(scene_id)
    return sample_objectnav_episodes(scene_id, sim.navgrid, sim.objects, 1, seed, sim_config.episodes,
                                     cache=cache, success_distance=sim.success_distance)[0]


class SimRobot:
    """The simulated robot node; :meth:`start` begins publishing, :meth:`close` ends it."""

    def __init__(self, config: SimRobotConfig | None = None, sim_config: SimConfig | None = None) -> None:
        self.config = cfg = config if config is not None else SimRobotConfig()
        self.sim_config = sim_config if sim_config is not None else SimConfig()
        self.sim = make_simulator(self.sim_config)
        cache = DistanceFieldCache()
        self.episode = load_episode(self.sim, self.sim_config, cfg.split, cfg.episode, cfg.seed, cache)
        self._oracle = EpisodeRunner(self.sim, fields=cache).oracle(self.episode)
        self.sim.reset_to(self.episode.scene_id, self.episode.start)
        self._pose = self.episode.start
        self._lock = threading.Lock()
        self._cmd = (0.0, 0.0)
        self._cmd_at = -math.inf
        self.collisions = 0
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self.node = Node(cfg.node_name, context=self._context)
        self._rgb_pub = self.node.create_publisher(Image, cfg.rgb_topic, QUEUE_DEPTH)
        self._depth_pub = self.node.create_publisher(Image, cfg.depth_topic, QUEUE_DEPTH)
        self._odom_pub = self.node.create_publisher(Odometry, cfg.odom_topic, QUEUE_DEPTH)
        self.node.create_subscription(Twist, cfg.cmd_vel_topic, self._on_cmd, QUEUE_DEPTH)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self._running = threading.Event()
        self._threads: list[threading.Thread] = []

    # -- what a test or the CLI reads ------------------------------------------------------
    @property
    def pose(self) -> Pose:
        with self._lock:
            return self._pose

    def goal_distance(self) -> float:
        """Metres from the current pose to the goal (the success measure)."""
        return self._oracle.goal_distance(self.pose)

    @property
    def success(self) -> bool:
        return self.goal_distance() < self.sim.success_distance

    def info(self) -> dict[str, object]:
        ep = self.episode
        return {"scene_id": ep.scene_id, "episode_id": ep.episode_id, "goal": ep.goal_category,
                "start": ep.start.to_list(), "geodesic_distance": ep.geodesic_distance,
                "success_distance": self.sim.success_distance}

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
        self.sim.close()

    def __enter__(self) -> SimRobot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the world loop --------------------------------------------------------------------
    def _on_cmd(self, msg: Twist) -> None:
        with self._lock:
            self._cmd = (float(msg.linear.x), float(msg.angular.z))
            self._cmd_at = time.monotonic()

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
            pose = self._pose
        if linear == 0.0 and angular == 0.0:
            return
        turned = Pose(pose.x, pose.y, wrap_angle(pose.yaw + angular * dt))
        if linear != 0.0:  # backwards: move along the reversed heading, keep the heading
            back = linear < 0.0
            heading = Pose(turned.x, turned.y, wrap_angle(turned.yaw + math.pi)) if back else turned
            moved, collided, _ = self.sim.kinematics.move(heading, abs(linear) * dt)
            turned = Pose(moved.x, moved.y, turned.yaw)
            self.collisions += int(collided)
        with self._lock:
            self._pose = turned

    def _publish_odom(self) -> None:
        cfg = self.config
        pose = self.pose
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
        obs = self.sim.render_at(self.pose)
        stamp = self.node.get_clock().now().to_msg()
        self._rgb_pub.publish(rgb_to_image(obs.rgb, stamp, self.config.camera_frame))
        self._depth_pub.publish(depth_to_image(obs.depth, stamp, self.config.camera_frame))
