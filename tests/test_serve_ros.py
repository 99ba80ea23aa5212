"""The ROS 2 side without the server: message conversions, the simulated robot <-> bridge
round trip over real DDS on loopback, the relay executing an action through them, and
the safety stops (stale odometry, stale frames)."""

from __future__ import annotations

import math
import threading

import cv2
import numpy as np
import pytest

from serve_helpers import isolate_ros, small_sim_config, wait_until

isolate_ros()

import rclpy  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image  # noqa: E402

from compassnav.serve.motion import MotionPlan, Phase  # noqa: E402
from compassnav.serve.relay import Relay, RelayError  # noqa: E402
from compassnav.serve.relay_config import RelayConfig, RosBridgeConfig  # noqa: E402
from compassnav.serve.ros.bridge import RosRobot  # noqa: E402
from compassnav.serve.ros.convert import (  # noqa: E402
    compressed_to_rgb,
    image_to_depth,
    image_to_rgb,
    quaternion_to_yaw,
    yaw_to_quaternion,
)
from compassnav.serve.ros.sim_robot import SimRobot, SimRobotConfig  # noqa: E402
from compassnav.sim.types import wrap_angle  # noqa: E402

RNG = np.random.default_rng(0)
TOPIC_WAIT_S = 15.0


# -- conversions -----------------------------------------------------------------------------
def test_padded_bgr_rows_convert_to_rgb() -> None:
    rgb = RNG.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    pad = 3
    rows = np.concatenate([rgb[:, :, ::-1].reshape(4, 15), np.zeros((4, pad), np.uint8)], axis=1)
    msg = Image(height=4, width=5, encoding="bgr8", step=15 + pad, data=rows.tobytes())
    np.testing.assert_array_equal(image_to_rgb(msg), rgb)


def test_depth_in_millimetres_and_big_endian_metres_read_as_metres() -> None:
    mm = np.array([[0, 1500], [65535, 250]], dtype=np.uint16)
    msg = Image(height=2, width=2, encoding="16UC1", step=4, data=mm.astype("<u2").tobytes())
    np.testing.assert_allclose(image_to_depth(msg), mm / 1000.0, rtol=1e-6)
    m = np.array([[1.25, np.nan], [-1.0, np.inf]], dtype=np.float32)
    msg = Image(height=2, width=2, encoding="32FC1", is_bigendian=1, step=8, data=m.astype(">f4").tobytes())
    np.testing.assert_array_equal(image_to_depth(msg), np.array([[1.25, 0.0], [0.0, 0.0]], np.float32))


def test_compressed_png_reads_as_rgb_and_unknown_encodings_are_refused() -> None:
    rgb = RNG.integers(0, 256, (6, 7, 3), dtype=np.uint8)
    ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    assert ok
    np.testing.assert_array_equal(compressed_to_rgb(CompressedImage(format="png", data=png.tobytes())), rgb)
    with pytest.raises(ValueError, match="yuv422"):
        image_to_rgb(Image(height=1, width=1, encoding="yuv422", step=2, data=b"\0\0"))


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5, math.pi])
def test_yaw_survives_a_quaternion(yaw: float) -> None:
    assert abs(wrap_angle(quaternion_to_yaw(yaw_to_quaternion(yaw)) - yaw)) < 1e-9


# -- the simulated robot and the bridge ------------------------------------------------------
@pytest.fixture(scope="module")
def sim_robot():
    with SimRobot(SimRobotConfig(camera_rate_hz=10.0), small_sim_config()) as robot:
        yield robot


@pytest.fixture()
def bridge():
    with RosRobot() as robot:
        yield robot


def test_the_bridge_receives_the_simulated_robots_frames_and_pose(sim_robot: SimRobot, bridge: RosRobot) -> None:
    wait_until(lambda: bridge.latest_frame() is not None and bridge.latest_odom() is not None, TOPIC_WAIT_S,
               "a frame and a pose over ROS")
    frame = bridge.latest_frame()
    width, height = sim_robot.base.sim_config.camera.width, sim_robot.base.sim_config.camera.height
    assert frame.rgb.shape == (height, width, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (height, width) and frame.depth.dtype == np.float32
    expected = sim_robot.base.render()
    np.testing.assert_array_equal(frame.rgb, expected.rgb)  # the robot stands still: the same view
    np.testing.assert_array_equal(frame.depth, expected.depth)
    pose = bridge.latest_odom().pose
    assert (pose.x, pose.y) == pytest.approx((sim_robot.base.pose.x, sim_robot.base.pose.y))


def test_the_relay_executes_an_action_on_the_simulated_robot(sim_robot: SimRobot, bridge: RosRobot) -> None:
    relay = Relay(bridge, client=None, config=RelayConfig())  # no server: one action, executed directly
    frame, odom = relay.wait_for_sensors(since=-math.inf)
    start = odom.pose
    plan = MotionPlan.from_primitives(["turn_left", "turn_left", "move_forward", "move_forward"], 30.0, 0.25)
    outcome = relay.execute(plan)
    end = sim_robot.base.pose
    target = start.moved(0.0, plan.turn)
    assert abs(wrap_angle(end.yaw - target.yaw)) < math.radians(5.0)
    moved = math.hypot(end.x - start.x, end.y - start.y)
    if outcome == Phase.DONE.value:
        assert moved == pytest.approx(plan.distance, abs=0.06)
    else:  # a wall in the way: the simulated kinematics stopped it, and the controller saw that
        assert outcome == Phase.BLOCKED.value and moved < plan.distance


STALE_CMD, STALE_ODOM = "/stale_test/cmd_vel", "/stale_test/odom"
"""Topics of the safety tests, away from the simulated robot's (it may still be running)."""


class _CmdListener:
    """A plain rclpy node that hears the commands and can publish odometry, in its own context."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("cmd_listener", context=self.context)
        self.twists: list[tuple[float, float]] = []
        self.node.create_subscription(Twist, STALE_CMD, lambda m: self.twists.append((m.linear.x, m.angular.z)),
                                      10)
        self.odom = self.node.create_publisher(Odometry, STALE_ODOM, 10)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.executor.shutdown()
        self.thread.join()
        self.node.destroy_node()
        self.context.try_shutdown()


def test_stale_odometry_makes_the_bridge_publish_a_zero_twist() -> None:
    """No simulated robot here: odometry is published once, then goes stale while a
    forward command stands; the bridge's watchdog cancels it."""
    listener = _CmdListener()
    cfg = RosBridgeConfig(odom_topic=STALE_ODOM, cmd_vel_topic=STALE_CMD, cmd_timeout_s=60.0, odom_max_age_s=0.3)
    try:
        with RosRobot(cfg) as robot:
            wait_until(lambda: listener.node.count_publishers(STALE_CMD) > 0
                       and robot.node.count_publishers(STALE_ODOM) > 0, TOPIC_WAIT_S, "discovery")
            def heard() -> bool:  # published until heard: one message may precede the match
                listener.odom.publish(Odometry())
                return robot.latest_odom() is not None

            wait_until(heard, TOPIC_WAIT_S, "the odometry message", poll_s=0.05)
            robot.send_velocity(0.2, 0.0)
            wait_until(lambda: (0.2, 0.0) in listener.twists, TOPIC_WAIT_S, "the forward command")
            wait_until(lambda: listener.twists[-1] == (0.0, 0.0), 5.0, "the watchdog's zero Twist")
    finally:
        listener.close()


def test_no_fresh_frame_stops_the_robot_and_fails_clearly() -> None:
    listener = _CmdListener()
    try:
        with RosRobot(RosBridgeConfig(rgb_topic="/stale_test/rgb", depth_topic="/stale_test/depth",
                                      odom_topic=STALE_ODOM, cmd_vel_topic=STALE_CMD)) as robot:
            wait_until(lambda: listener.node.count_publishers(STALE_CMD) > 0, TOPIC_WAIT_S, "discovery")
            relay = Relay(robot, client=None, config=RelayConfig(sensor_wait_s=0.5))
            with pytest.raises(RelayError, match="no camera frame received"):
                relay.wait_for_sensors(since=-math.inf)
            wait_until(lambda: bool(listener.twists), TOPIC_WAIT_S, "a command")
            assert set(listener.twists) == {(0.0, 0.0)}
    finally:
        listener.close()


def test_an_unusable_image_stream_is_refused_and_the_bridge_keeps_listening() -> None:
    listener = _CmdListener()
    rgb_topic, depth_topic = "/stale_test/rgb", "/stale_test/depth"
    rgb_pub = listener.node.create_publisher(Image, rgb_topic, 10)
    depth_pub = listener.node.create_publisher(Image, depth_topic, 10)
    bad = Image(height=1, width=1, encoding="yuv422", step=2, data=b"\0\0")
    good = Image(height=1, width=1, encoding="rgb8", step=3, data=b"\1\2\3")
    depth = Image(height=1, width=1, encoding="32FC1", step=4, data=np.float32(1.5).tobytes())
    try:
        with RosRobot(RosBridgeConfig(rgb_topic=rgb_topic, depth_topic=depth_topic, odom_topic=STALE_ODOM,
                                      cmd_vel_topic=STALE_CMD)) as robot:
            def received(msg: Image) -> bool:
                rgb_pub.publish(msg)
                depth_pub.publish(depth)
                return robot.latest_frame() is not None

            with pytest.raises(AssertionError, match="timed out"):
                wait_until(lambda: received(bad), 1.0, "a frame", poll_s=0.05)
            wait_until(lambda: received(good), TOPIC_WAIT_S, "a frame after the bad ones", poll_s=0.05)
            assert robot.latest_frame().rgb.tolist() == [[[1, 2, 3]]]
            assert robot.latest_frame().depth.tolist() == [[1.5]]
    finally:
        listener.close()
