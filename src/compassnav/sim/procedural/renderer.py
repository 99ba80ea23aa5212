"""Choosing a renderer for a :class:`SceneMesh`.

Two backends draw the same picture (same camera model, same shading from
:mod:`shading`): ``gl`` rasterises with moderngl on headless EGL and is ~3x faster;
``ray`` casts rays with embree and needs no system libraries (pip wheels only). ``auto``
takes ``gl`` and falls back to ``ray`` with a warning naming why, so a machine without
Mesa's EGL still runs everything, only slower.
"""

from __future__ import annotations

import warnings
from typing import Protocol, runtime_checkable

import numpy as np

from compassnav.sim.mesh import SceneMesh
from compassnav.sim.types import CameraIntrinsics, Pose

BACKENDS = ("auto", "gl", "ray")


@runtime_checkable
class Renderer(Protocol):
    """Draws RGB, z-depth and instance ids of one mesh from level cameras at agent poses."""

    intrinsics: CameraIntrinsics
    camera_height: float

    def render(self, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(rgb (H, W, 3) uint8, depth (H, W) float32 metres along the optical axis,
        0 = no hit, instance (H, W) int32, 0 = structure)``, row 0 at the image top.
        The arrays are fresh each call: callers may keep them."""

    def close(self) -> None:
        """Release the backend's resources; the renderer is unusable afterwards."""


def make_renderer(
    mesh: SceneMesh, intrinsics: CameraIntrinsics, camera_height: float, backend: str = "auto"
) -> Renderer:
    """A renderer of ``mesh`` for cameras ``camera_height`` metres above the floor."""
    if backend not in BACKENDS:
        raise ValueError(
            f"unknown renderer backend {backend!r}; expected one of {', '.join(BACKENDS)}"
        )
    if backend in ("auto", "gl"):
        from compassnav.sim.procedural.render_gl import GLRenderer, GLUnavailableError

        try:
            return GLRenderer(mesh, intrinsics, camera_height)
        except GLUnavailableError as exc:
            if backend == "gl":
                raise
            warnings.warn(
                f"gl renderer unavailable ({exc}); falling back to the slower embree ray renderer. "
                "Install Mesa EGL (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1) for gl.",
                RuntimeWarning,
                stacklevel=2,
            )
    from compassnav.sim.procedural.render_ray import RayRenderer

    return RayRenderer(mesh, intrinsics, camera_height)
