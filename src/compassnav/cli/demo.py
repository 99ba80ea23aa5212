"""`compassnav demo`: the main job on the embedded default."""

from __future__ import annotations


def demo() -> None:
    raise NotImplementedError("filled in by the integrator")
