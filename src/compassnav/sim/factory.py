"""Build the simulator a config asks for, importing backends only when asked."""

from __future__ import annotations

import importlib

from compassnav.sim.config import SimConfig
from compassnav.sim.protocol import Simulator


def make_simulator(config: SimConfig | None = None) -> Simulator:
    """The procedural simulator by default; habitat-sim when ``config.backend == "habitat"``; the scene folders of ``sim.scene_dir`` when ``"glb"``;
    ``"package.module:Factory"`` imports ``Factory`` and returns ``Factory(config)``."""
    config = config or SimConfig()
    if config.backend == "procedural":
        from compassnav.sim.procedural.simulator import ProceduralSimulator

        return ProceduralSimulator(config)
    if config.backend == "glb":
        from compassnav.sim.glb.simulator import GlbSimulator

        return GlbSimulator(config)
    if config.backend == "habitat":
        raise NotImplementedError(
            "the habitat-sim backend is not part of this release: install habitat-sim with conda on a "
            "GPU machine and use the procedural backend meanwhile"
        )
    module, _, name = config.backend.partition(":")
    try:
        factory = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"sim.backend {config.backend!r}: cannot import {name} from {module} ({exc})") from exc
    return factory(config)


def render_info_without_scene(config: SimConfig) -> dict[str, str | None] | None:
    """What ``make_simulator(config).render_info()`` will say once a scene is loaded, where the
    backend knows it without loading one (the procedural houses: the renderer is chosen by
    the config and the machine, not the scene, so an empty scene probes it instead of a ~2 s
    catalog house); None where a scene must be loaded to know."""
    if config.backend != "procedural":
        return None
    from compassnav.sim.procedural.renderer import probe_render_info

    return dict(probe_render_info(config.renderer))
