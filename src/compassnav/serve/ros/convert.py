"""ROS 2 messages <-> numpy, without cv_bridge (which needs a ROS install).

``sensor_msgs/Image`` rows are ``step`` bytes long (possibly padded past
``width * bytes_per_pixel``) and may be big-endian; both are honoured. Depth is returned
in float32 metres with 0 = no return, whether it came as ``32FC1`` metres (NaN / inf /
negative -> 0) or ``16UC1`` millimetres (the RealSense / OpenNI convention).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from geometry_msgs.msg import Quaternion
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header

from compassnav.sim.types import Pose

RGB_ENCODINGS = {"rgb8": (3, False), "bgr8": (3, True), "rgba8": (4, False), "bgra8": (4, True)}
"""Colour encodings read: channels, and whether the channels are in BGR order."""
DEPTH_ENCODINGS = {"32FC1": (np.float32, 1.0), "16UC1": (np.uint16, 1e-3), "mono16": (np.uint16, 1e-3)}
"""Depth encodings read: the pixel type and its scale to metres."""


def _rows(msg: Image, bytes_per_pixel: int) -> np.ndarray:
    """The image's pixel bytes as an (height, width * bpp) uint8 array, padding dropped."""
    need = msg.width * bytes_per_pixel
    if msg.step < need or len(msg.data) < msg.step * msg.height:
        raise ValueError(f"Image {msg.width}x{msg.height} {msg.encoding!r}: step {msg.step} and "
                         f"{len(msg.data)} data bytes are too few")
    buf = np.frombuffer(msg.data, dtype=np.uint8, count=msg.step * msg.height)
    return buf.reshape(msg.height, msg.step)[:, :need]


def image_to_rgb(msg: Image) -> np.ndarray:
    """An rgb8 / bgr8 / rgba8 / bgra8 Image as HxWx3 uint8 RGB."""
    if msg.encoding not in RGB_ENCODINGS:
        raise ValueError(f"colour Image encoding {msg.encoding!r} is not one of {', '.join(RGB_ENCODINGS)}")
    channels, bgr = RGB_ENCODINGS[msg.encoding]
    px = _rows(msg, channels).reshape(msg.height, msg.width, channels)[:, :, :3]
    return np.ascontiguousarray(px[:, :, ::-1] if bgr else px)


def compressed_to_rgb(msg: CompressedImage) -> np.ndarray:
    """A JPEG / PNG CompressedImage as HxWx3 uint8 RGB (OpenCV decodes to BGR)."""
    img = cv2.imdecode(np.frombuffer(msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"CompressedImage (format {msg.format!r}) is not a decodable JPEG/PNG")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def image_to_depth(msg: Image) -> np.ndarray:
    """A 32FC1 (metres) or 16UC1 (millimetres) Image as HxW float32 metres, 0 = no return."""
    if msg.encoding not in DEPTH_ENCODINGS:
        raise ValueError(f"depth Image encoding {msg.encoding!r} is not one of {', '.join(DEPTH_ENCODINGS)}")
    kind, scale = DEPTH_ENCODINGS[msg.encoding]
    dtype = np.dtype(kind).newbyteorder(">" if msg.is_bigendian else "<")
    raw = np.ascontiguousarray(_rows(msg, dtype.itemsize)).view(dtype).reshape(msg.height, msg.width)
    depth = raw.astype(np.float32) * np.float32(scale)
    depth[~np.isfinite(depth) | (depth < 0)] = 0.0
    return depth


def rgb_to_image(rgb: np.ndarray, stamp, frame_id: str) -> Image:  # noqa: ANN001 (builtin_interfaces Time)
    """HxWx3 uint8 RGB as an rgb8 Image."""
    h, w = rgb.shape[:2]
    return Image(header=_header(stamp, frame_id), height=h, width=w, encoding="rgb8", is_bigendian=0,
                 step=w * 3, data=np.ascontiguousarray(rgb, dtype=np.uint8).tobytes())


def depth_to_image(depth_m: np.ndarray, stamp, frame_id: str) -> Image:  # noqa: ANN001
    """HxW metres as a 32FC1 Image (little-endian)."""
    h, w = depth_m.shape
    data = np.ascontiguousarray(depth_m, dtype="<f4").tobytes()
    return Image(header=_header(stamp, frame_id), height=h, width=w, encoding="32FC1", is_bigendian=0,
                 step=w * 4, data=data)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def quaternion_to_yaw(q: Quaternion) -> float:
    """The rotation's heading about z (roll and pitch of a ground robot ignored)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def odometry_pose(msg) -> Pose:  # noqa: ANN001 (nav_msgs/Odometry)
    p = msg.pose.pose
    return Pose(float(p.position.x), float(p.position.y), quaternion_to_yaw(p.orientation))


def _header(stamp, frame_id: str) -> Header:  # noqa: ANN001
    return Header(stamp=stamp, frame_id=frame_id)
