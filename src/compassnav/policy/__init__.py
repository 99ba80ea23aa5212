"""Navigation policies and the Stop Agent (docs/architecture.md, layer ``policy/``).

A :class:`~compassnav.policy.base.Policy` answers one decision (annotated image, prompt,
offered candidates -> response text and chosen id); baselines (:mod:`.baselines`), any
OpenAI-compatible endpoint (:mod:`.openai`, on :mod:`compassnav.endpoint`) and a local
transformers checkpoint (:mod:`.local`, on :mod:`compassnav.models`) implement it. The Stop Agent is :mod:`.stop`, prompt history variants are
:mod:`.history`, the CLI's spec strings :mod:`.spec`. Importing this package loads no
model stack (torch, transformers, httpx are imported when a model policy is built).
"""

from compassnav.policy.base import Policy, PolicyInput, PolicyOutput, Prompt, parse_choice
from compassnav.policy.spec import Spec, make_policy, make_stop, parse_spec
from compassnav.policy.stop import StopAgent, StopAnswer, StopInput

__all__ = [
    "Policy",
    "PolicyInput",
    "PolicyOutput",
    "Prompt",
    "Spec",
    "StopAgent",
    "StopAnswer",
    "StopInput",
    "make_policy",
    "make_stop",
    "parse_choice",
    "parse_spec",
]
