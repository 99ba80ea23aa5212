"""The paper's decision space, independent of any simulator backend.

Depth -> candidate polar actions (:mod:`.apm`), the explored map (:mod:`.explore_map`),
numbered arrows on the image (:mod:`.overlay`), turn-then-move execution
(:mod:`.controller`, Algorithm 1) and the oracle's geodesic annotation of every
candidate (:mod:`.oracle`).
"""

from compassnav.decision.actions import (
    TURN_AROUND_ID,
    Candidate,
    PolarAction,
    landing_points,
    turn_around_candidate,
)
from compassnav.decision.apm import (
    ActionProposalConfig,
    RayCast,
    cast_rays,
    propose,
    select_actions,
)
from compassnav.decision.controller import Execution, execute, num_primitive_steps, translate
from compassnav.decision.explore_map import ExploredMap, ExploredMapConfig
from compassnav.decision.oracle import (
    DistanceLookup,
    EpisodeOracle,
    annotate,
    optimal_id,
    reached_points,
)
from compassnav.decision.overlay import (
    OverlayStyle,
    compose_iin,
    draw_candidates,
    project_candidates,
)

__all__ = [
    "TURN_AROUND_ID",
    "ActionProposalConfig",
    "Candidate",
    "DistanceLookup",
    "EpisodeOracle",
    "Execution",
    "ExploredMap",
    "ExploredMapConfig",
    "OverlayStyle",
    "PolarAction",
    "RayCast",
    "annotate",
    "cast_rays",
    "compose_iin",
    "draw_candidates",
    "execute",
    "landing_points",
    "num_primitive_steps",
    "optimal_id",
    "project_candidates",
    "propose",
    "reached_points",
    "select_actions",
    "translate",
    "turn_around_candidate",
]
