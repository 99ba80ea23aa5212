"""Deployment (docs/architecture.md, layer ``serve/``): the navigation server (a robot's frame and
pose in, the paper's decision and Algorithm 1's primitives out), and the robot side: the
relay, the ROS 2 bridge and a simulated ROS 2 robot.

The server is :func:`compassnav.serve.app.create_app` (FastAPI; ``compassnav serve``);
a session's state is :class:`~compassnav.serve.session.NavSession`. Importing this
package loads neither FastAPI nor rclpy.
"""

from compassnav.serve.config import TOKEN_ENV, LimitsConfig, ServeConfig

__all__ = ["TOKEN_ENV", "LimitsConfig", "ServeConfig"]
