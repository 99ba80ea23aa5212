"""`compassnav decide`: the oracle-greedy agent's decisions, as images and JSON."""

from __future__ import annotations


def decide() -> None:
    raise NotImplementedError("compassnav decide lands with the decision layer (issue 3)")
