"""The relay's configuration: the server it talks to, the camera it describes, its loop
timing and safety ages, the motion controller, and the robot link (ROS 2 topics or the
plain-HTTP listener; plain pydantic here, so nothing of ROS is imported to read it). Loaded from YAML with ``--config`` and
dotted ``--set`` overrides like every compassnav config."""

from __future__ import annotations

from pydantic import Field

from compassnav.config import StrictModel
from compassnav.serve.motion import MotionConfig


class ServerConfig(StrictModel):
    url: str = Field("http://127.0.0.1:8000", description="the navigation server's base URL")
    token: str | None = Field(None, description="bearer token the server expects (None: no Authorization header)")
    timeout_s: float = Field(60.0, gt=0.0, description="one request's longest wait, s (a 7B decision takes seconds)")
    retries: int = Field(3, ge=0, le=20, description="retries of a request the server answers 503 (saturated)")
    backoff_s: float = Field(1.0, gt=0.0, description="first retry delay, s, doubling (unless Retry-After says)")
    rgb_format: str = Field("jpeg", pattern="^(jpeg|png)$", description="how frames are sent (the authors: JPEG)")


class CameraInfo(StrictModel):
    """The camera the robot's frames come from, as the server needs it to propose actions.
    Width and height are taken from the first frame; a field left None takes the server's
    default (the authors' decision view: 131 deg, 1.5 m, pitch -0.45 rad)."""

    hfov_deg: float | None = Field(None, gt=10.0, lt=170.0, description="horizontal FOV, degrees")
    height_m: float | None = Field(None, gt=0.05, lt=2.5, description="camera height above the floor, metres")
    pitch: float | None = Field(None, gt=-1.5, lt=1.5, description="camera tilt, rad, negative = down")


class RosBridgeConfig(StrictModel):
    """The node's topics and safety limits; each is also a ROS parameter of the same name
    (``--ros-args -p odom_topic:=/wheel_odom`` overrides it)."""

    node_name: str = Field("compassnav_relay", description="the ROS node's name")
    rgb_topic: str = Field("/camera/color/image_raw", description="RGB sensor_msgs/Image (or CompressedImage)")
    rgb_compressed: bool = Field(False, description="rgb_topic carries sensor_msgs/CompressedImage (JPEG/PNG)")
    depth_topic: str = Field("/camera/aligned_depth_to_color/image_raw",
                             description="depth sensor_msgs/Image aligned with the RGB (32FC1 m or 16UC1 mm)")
    odom_topic: str = Field("/odom", description="nav_msgs/Odometry")
    cmd_vel_topic: str = Field("/cmd_vel", description="geometry_msgs/Twist output")
    status_topic: str = Field("/compassnav/status", description="std_msgs/String: why navigation ended (latched)")
    watchdog_rate_hz: float = Field(10.0, gt=0.0, le=200.0, description="safety checks per second")
    cmd_timeout_s: float = Field(0.5, gt=0.0, description="a non-zero command not renewed for this long is "
                                 "cancelled with a zero Twist, s")
    odom_max_age_s: float = Field(0.5, gt=0.0, description="odometry older than this stops the robot, s")
    max_linear: float = Field(0.5, gt=0.0, description="hard clip of published linear.x, m/s")
    max_angular: float = Field(1.5, gt=0.0, description="hard clip of published angular.z, rad/s")


class HttpRobotConfig(StrictModel):
    """Where the relay listens for a plain-HTTP robot (:mod:`compassnav.serve.http_robot`)."""

    host: str = Field("127.0.0.1", description="address the relay listens on for the robot")
    port: int = Field(8765, ge=0, le=65535, description="port the relay listens on (0: any free one)")
    max_image_pixels: int = Field(3840 * 2160, ge=256, description="largest frame (width x height) accepted; "
                                  "the header is checked before decompression")
    close_grace_s: float = Field(2.0, ge=0.0, description="on close, how long the relay keeps listening until "
                                 "the robot has polled once more and heard that navigation is done, s")


class RelayConfig(StrictModel):
    """One relay: decisions from the server, executed on the robot by the motion controller."""

    server: ServerConfig = ServerConfig()
    camera: CameraInfo = CameraInfo()
    motion: MotionConfig = MotionConfig()
    ros: RosBridgeConfig = RosBridgeConfig()
    http: HttpRobotConfig = HttpRobotConfig()
    task: str = Field("objectnav", pattern="^(objectnav|iin)$", description="the navigation task")
    control_rate_hz: float = Field(20.0, gt=0.0, le=200.0, description="motion-controller ticks per second")
    settle_s: float = Field(0.3, ge=0.0, le=10.0, description="wait after an action before the next frame counts, s "
                            "(motion blur, a camera pipeline's latency)")
    frame_max_age_s: float = Field(1.0, gt=0.0, description="a frame older than this is stale, s: no decision on it")
    odom_max_age_s: float = Field(0.5, gt=0.0, description="odometry older than this is stale, s: safety stop")
    sensor_wait_s: float = Field(10.0, gt=0.0, description="longest wait for a fresh frame and pose before "
                                 "the relay gives up with an error, s")
    connect_wait_s: float = Field(60.0, gt=0.0, description="longest wait for the robot's first frame and pose "
                                  "(the robot may start after the relay), s")
    max_decisions: int = Field(100, ge=1, description="decisions before the relay ends without STOP")
    max_move_m: float = Field(2.0, gt=0.0, le=10.0, description="longest move the relay drives, metres, whatever "
                              "a server commands (the paper's longest, r_max 1.7 m, is 1.75 m on the 0.25 m grid); "
                              "a server that offers a shorter maximum is held to its own")
