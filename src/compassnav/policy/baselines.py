"""Baseline policies: the oracle, a seeded random choice, and "go straight".

* ``oracle``: the argmin of the annotated geodesic distances (ties: the lower id; nothing
  reachable: turn around if offered, else the first candidate) - the upper bound of the
  decision space and the label every Compass-Data sample carries;
* ``random``: uniform over the offered candidates, reseeded per episode from
  (seed, episode id), so results do not depend on worker scheduling;
* ``forward``: the candidate with the smallest |theta| (ties: the lower id);
* ``first``: the lowest offered arrow id (1 whenever arrows are offered: the most frequent
  optimum of Compass-Data), turn-around only when nothing else is offered;
* ``longest``: the arrow with the largest r (ties: the lower id).

``first`` and ``longest`` look at no image: with ``random`` and ``forward`` they are the
heuristics a trained navigator must beat (issue 18's rows).
"""

from __future__ import annotations

import zlib

import numpy as np

from compassnav.decision.actions import TURN_AROUND_ID
from compassnav.policy.base import PolicyInput, PolicyOutput, answer_text


class _Baseline:
    name = "baseline"

    def begin_episode(self, episode_id: str) -> None:
        pass

    def close(self) -> None:
        pass

    def pick(self, inp: PolicyInput) -> int:
        raise NotImplementedError

    def act(self, inp: PolicyInput) -> PolicyOutput:
        if not inp.candidates:
            raise ValueError("a policy needs at least one offered candidate")
        k = self.pick(inp)
        return PolicyOutput(answer_text(k), k)


class OraclePolicy(_Baseline):
    name = "oracle"

    def pick(self, inp: PolicyInput) -> int:
        if inp.distances is None:
            raise ValueError("the oracle policy needs the candidates' distances")
        options = [(d, c.id) for c, d in zip(inp.candidates, inp.distances, strict=True) if d is not None]
        if options:
            return min(options)[1]
        ids = inp.valid_ids
        return TURN_AROUND_ID if TURN_AROUND_ID in ids else ids[0]


class RandomPolicy(_Baseline):
    name = "random"

    def __init__(self, seed: int = 0) -> None:
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def begin_episode(self, episode_id: str) -> None:
        self.rng = np.random.default_rng([self.seed, zlib.crc32(episode_id.encode())])

    def pick(self, inp: PolicyInput) -> int:
        return inp.valid_ids[int(self.rng.integers(len(inp.candidates)))]


class ForwardPolicy(_Baseline):
    name = "forward"

    def pick(self, inp: PolicyInput) -> int:
        return min((abs(c.theta), c.id) for c in inp.candidates)[1]


class FirstPolicy(_Baseline):
    name = "first"

    def pick(self, inp: PolicyInput) -> int:
        arrows = [c.id for c in inp.candidates if c.id != TURN_AROUND_ID]
        return min(arrows) if arrows else inp.valid_ids[0]


class LongestPolicy(_Baseline):
    name = "longest"

    def pick(self, inp: PolicyInput) -> int:
        arrows = [c for c in inp.candidates if c.id != TURN_AROUND_ID] or inp.candidates
        return min((-c.r, c.id) for c in arrows)[1]
