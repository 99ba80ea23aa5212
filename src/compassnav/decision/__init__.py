"""The paper's decision space, independent of any simulator backend.

Depth -> candidate polar actions (:mod:`.apm`), the explored map (:mod:`.explore_map`),
numbered arrows on the image (:mod:`.overlay`), turn-then-move execution
(:mod:`.controller`, Algorithm 1), the oracle's geodesic annotation of every
candidate (:mod:`.oracle`), what a chooser sees and answers (:mod:`.choice`), the IIN
goal photo (:mod:`.goal_view`), a decision's ground truth (:mod:`.truth`), the
oracle-greedy chooser (:mod:`.greedy`), the model input of a decision (:mod:`.model_input`:
the overlay and the prompt, one builder for data and policy) and every setting of these
(:mod:`.config`).
"""

from compassnav.decision.actions import (
    TURN_AROUND_ID,
    Candidate,
    PolarAction,
    landing_points,
    turn_around_candidate,
)
from compassnav.decision.apm import (
    RayCast,
    cast_rays,
    propose,
    select_actions,
)
from compassnav.decision.choice import (
    ESCAPE_ID,
    STOP_ID,
    Choice,
    Chooser,
    DecisionStep,
    DecisionView,
)
from compassnav.decision.config import ActionProposalConfig, ExploredMapConfig, GreedyPolicyConfig
from compassnav.decision.controller import (
    Execution,
    dry_run,
    execute,
    num_primitive_steps,
    replay,
    translate,
)
from compassnav.decision.explore_map import ExploredMap
from compassnav.decision.goal_view import episode_goal_photo, goal_photo
from compassnav.decision.greedy import GreedyPolicy, PolicyState
from compassnav.decision.model_input import STOP_TASK, ModelInput, model_input, stop_model_input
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
from compassnav.decision.truth import GroundTruth

__all__ = [
    "STOP_TASK",
    "ESCAPE_ID",
    "STOP_ID",
    "TURN_AROUND_ID",
    "ActionProposalConfig",
    "Candidate",
    "Choice",
    "Chooser",
    "DecisionStep",
    "DecisionView",
    "GreedyPolicy",
    "GroundTruth",
    "GreedyPolicyConfig",
    "ModelInput",
    "PolicyState",
    "dry_run",
    "replay",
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
    "episode_goal_photo",
    "execute",
    "goal_photo",
    "landing_points",
    "model_input",
    "stop_model_input",
    "num_primitive_steps",
    "optimal_id",
    "project_candidates",
    "propose",
    "reached_points",
    "select_actions",
    "translate",
    "turn_around_candidate",
]
