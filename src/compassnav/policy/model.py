"""A model behind the policy and the Stop Agent: something that turns a prompt and images
into text, restricted (where the backend can) to ``<answer>k</answer>`` for given ids.

:class:`Generator` is what the OpenAI-compatible client (:mod:`.openai`) and the local
transformers model (:mod:`.local`) implement; :class:`ModelPolicy` makes a navigation
:class:`~compassnav.policy.base.Policy` of one. A generator returns ``None`` when nothing
came back (the endpoint failed after its retries): the caller counts that like an
unparsable answer.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from compassnav.policy.base import PolicyInput, PolicyOutput, Prompt, parse_choice


class Generator(Protocol):
    name: str

    def generate(self, prompt: Prompt, images: list[np.ndarray], valid_ids: list[int]) -> str | None:
        """The model's text for ``prompt`` and ``images`` (in order); decoding is masked to
        an answer among ``valid_ids`` where supported."""

    def stats(self) -> dict[str, int]:
        """Counters (requests, retries, cache hits...) for the run's results."""

    def close(self) -> None: ...


class ModelPolicy:
    """A navigation policy backed by a :class:`Generator`: the images are the previous
    annotated views (history, oldest first) and then the current one."""

    def __init__(self, generator: Generator) -> None:
        self.generator = generator
        self.name = generator.name

    def begin_episode(self, episode_id: str) -> None:
        pass

    def act(self, inp: PolicyInput) -> PolicyOutput:
        images = [*inp.history_images, inp.image]
        text = self.generator.generate(inp.prompt, images, inp.valid_ids)
        if text is None:
            return PolicyOutput("", None)
        return PolicyOutput(text, parse_choice(text, inp.valid_ids))

    def close(self) -> None:
        self.generator.close()
