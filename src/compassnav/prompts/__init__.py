"""What a navigation model reads and must write: the paper's prompt templates (Appendix
"PROMPTS", versioned package data, :mod:`.templates`) and the answer they ask for
(:mod:`.answers`: the ``<answer>k</answer>`` grammar, its masking regex, the response
budget).

A leaf layer (yaml and the standard library only): data generation, distillation, the
policies, training and the model and endpoint layers all import it, so no two of them
hold their own copy of a prompt or of the answer format.
"""

from compassnav.prompts.answers import (
    CLOSE,
    CONTINUE_ANSWER,
    MAX_RESPONSE_TOKENS,
    OPEN,
    STOP_ANSWER,
    answer_choice_regex,
    valid_strings,
)
from compassnav.prompts.templates import (
    NAV_TASKS,
    STOP_TASKS,
    Prompt,
    goal_display_name,
    raw_template,
    render_prompt,
    template_version,
)

__all__ = [
    "CLOSE",
    "CONTINUE_ANSWER",
    "MAX_RESPONSE_TOKENS",
    "NAV_TASKS",
    "OPEN",
    "STOP_ANSWER",
    "STOP_TASKS",
    "Prompt",
    "answer_choice_regex",
    "goal_display_name",
    "raw_template",
    "render_prompt",
    "template_version",
    "valid_strings",
]
