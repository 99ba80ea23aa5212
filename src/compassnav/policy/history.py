"""History variants of the navigation prompt (the paper's Table 7 ablation).

``none`` (default, as the authors' released code: the prompt has no history), ``text``
(a summary line per previous decision, appended to the user prompt) and ``frames`` (the
previous K annotated views are sent before the current one, with a sentence saying so).
The paper does not print its history templates: these are ours, versioned by
:data:`HISTORY_TEMPLATE_VERSION` and recorded in every run's resolved config.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field

from compassnav.config import StrictModel
from compassnav.policy.base import Prompt

HISTORY_TEMPLATE_VERSION = "history-1"

TEXT_HEADER = "\nHistory of your previous steps (oldest first):\n"
TEXT_LINE = "- step {step}: you chose action {choice} ({what})\n"
TEXT_EMPTY = "\nThis is the first step of the episode: there is no history yet.\n"
FRAMES_NOTE = ("\nThe first {k} image(s) are your previous annotated views (oldest first), "
               "with the action you chose then; the last image is your current view.\n")


class HistoryConfig(StrictModel):
    kind: Literal["none", "text", "frames"] = Field("none", description="paper Table 7: none (default), text, frames")
    k: int = Field(3, ge=1, le=16, description="previous decisions summarised or previous frames sent")


@dataclass(frozen=True)
class PastStep:
    step: int
    choice: str  # the id, "default move" or "stop"
    r: float
    theta: float
    frame: np.ndarray | None  # the annotated view it was chosen on


def describe(r: float, theta: float) -> str:
    deg = math.degrees(theta)
    turn = "no turn" if abs(deg) < 0.5 else f"turn {abs(deg):.0f} deg {'left' if deg > 0 else 'right'}"
    return f"{turn}, then move {r:.2f} m"


class History:
    """The last ``k`` decisions of an episode and how they enter the prompt."""

    def __init__(self, cfg: HistoryConfig) -> None:
        self.cfg = cfg
        self.steps: deque[PastStep] = deque(maxlen=cfg.k)

    def add(self, step: PastStep) -> None:
        if self.cfg.kind != "none":
            self.steps.append(step)

    def apply(self, prompt: Prompt) -> tuple[Prompt, list[np.ndarray]]:
        """The prompt with the history added, and the history images to send first."""
        if self.cfg.kind == "none":
            return prompt, []
        if self.cfg.kind == "text":
            if not self.steps:
                return Prompt(prompt.system, prompt.user + TEXT_EMPTY), []
            lines = "".join(TEXT_LINE.format(step=s.step, choice=s.choice, what=describe(s.r, s.theta))
                            for s in self.steps)
            return Prompt(prompt.system, prompt.user + TEXT_HEADER + lines), []
        frames = [s.frame for s in self.steps if s.frame is not None]
        if not frames:
            return prompt, []
        return Prompt(prompt.system, prompt.user + FRAMES_NOTE.format(k=len(frames))), frames
