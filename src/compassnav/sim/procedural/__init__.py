"""The embedded procedural simulator's worlds: seeded houses with typed rooms, furniture
placed by room-type priors, primitive meshes, a navigable grid and goal view points, and
:class:`ProceduralSimulator`, the embedded default backend of the ``Simulator`` protocol."""

from compassnav.sim.procedural.furniture import DISTRACTOR_CATEGORIES
from compassnav.sim.procedural.house import House, generate_house
from compassnav.sim.procedural.layout import ROOM_KINDS, Door, Room
from compassnav.sim.procedural.simulator import ProceduralSimulator, build_house
from compassnav.sim.types import GOAL_CATEGORIES

__all__ = ["DISTRACTOR_CATEGORIES", "GOAL_CATEGORIES", "ROOM_KINDS", "Door", "House", "ProceduralSimulator", "Room", "build_house", "generate_house"]
