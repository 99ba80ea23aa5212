"""Build the simulator a config asks for, importing optional backends only when asked."""

from __future__ import annotations

from compassnav.sim.config import SimConfig
from compassnav.sim.protocol import Simulator


def make_simulator(config: SimConfig | None = None) -> Simulator:
    """The procedural simulator by default; habitat-sim when ``config.backend == "habitat"``."""
    config = config or SimConfig()
    if config.backend == "procedural":
        from compassnav.sim.procedural.simulator import ProceduralSimulator

        return ProceduralSimulator(config)
    if config.backend == "habitat":
        raise NotImplementedError(
            "the habitat-sim backend is not part of this release: install habitat-sim with conda on a "
            "GPU machine and use the procedural backend meanwhile"
        )
    raise ValueError(f"unknown simulator backend {config.backend!r}")
