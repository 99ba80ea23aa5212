"""Candidate distance vectors: the one input every reward reads.

Distances arrive in several shapes: a dict of candidate id -> metres (JSON string keys
such as ``{"1": 2.1}`` allowed), a list indexed by id (the project's sample schema), a
JSON string of either, or a wrapper object ``{"distances": ...}`` as written into a
trainer's ground-truth column. :func:`parse_distances` turns all of them into one
:class:`DistanceVector`. ``None``, NaN and +/-inf mean *infeasible* (unreachable); the
rewards drop such candidates from the softmax and give 0 when one is chosen.

Malformed distances are a dataset bug, not policy output, so they raise
:class:`DistanceFormatError` with the offending entry instead of silently scoring 0. That
includes JSON nested too deeply for the parser and more than :data:`MAX_WRAPPER_DEPTH`
wrappers: no input reaches the trainer or the CLI as a ``RecursionError``. JSON text with
a key given twice is refused (which value wins would be invisible). Where distances come
from a dataset (``reward score``, exports), :func:`check_metres` also refuses an empty
vector and negative distances: metres to a goal are >= 0. The rewards themselves never
raise on what a *policy* writes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from numbers import Real
from typing import Any

import numpy as np

DISTANCE_KEYS = ("distances", "action_to_goal_dis")
"""Keys under which a wrapper object carries the distance map (ours, the public schema's)."""

MAX_WRAPPER_DEPTH = 4
"""Most ``{"distances": ...}`` wrappers read around one vector; ours writes one, and a
trainer may wrap that once more. Deeper nesting is a dataset bug, not a shape to search."""

TURN_AROUND_ID = 0
"""Candidate id of the turn-around action (docs/architecture.md, "Data contract")."""


class DistanceFormatError(ValueError):
    """A distance vector could not be read (bad key, bad value, duplicate id, bad JSON)."""


@dataclass(frozen=True)
class DistanceVector:
    """Candidate ids with their distances to the goal (metres).

    ``distances[k]`` belongs to ``ids[k]``; infeasible entries are NaN. Ids are unique,
    non-negative and sorted.
    """

    ids: tuple[int, ...]
    distances: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.ids) != len(self.distances):
            raise DistanceFormatError("ids and distances differ in length")

    def distance_of(self, choice: int | None) -> float:
        """The distance of candidate ``choice``; NaN if absent or infeasible."""
        if choice is None:
            return math.nan
        try:
            return self.distances[self.ids.index(choice)]
        except ValueError:
            return math.nan

    def feasible(self) -> list[float]:
        """Distances of the feasible candidates, in id order."""
        return [d for d in self.distances if math.isfinite(d)]

    def as_list(self) -> list[float | None]:
        """A list indexed by id (``None`` for gaps and infeasible ids)."""
        out: list[float | None] = [None] * (max(self.ids) + 1 if self.ids else 0)
        for i, d in zip(self.ids, self.distances, strict=True):
            out[i] = d if math.isfinite(d) else None
        return out


def _to_id(key: Any) -> int:
    if isinstance(key, bool):
        raise DistanceFormatError(f"candidate id must be an integer, got {key!r}")
    if isinstance(key, (int, np.integer)):
        value = int(key)
    elif isinstance(key, str) and key.strip().isascii() and key.strip().isdigit():
        value = int(key.strip())
    else:
        raise DistanceFormatError(f"candidate id must be a non-negative integer, got {key!r}")
    if value < 0:
        raise DistanceFormatError(f"candidate id must be non-negative, got {value}")
    return value


def _to_distance(value: Any, key: Any) -> float:
    """None / NaN / inf -> NaN (infeasible); numbers and numeric strings -> float."""
    if value is None:
        return math.nan
    if isinstance(value, bool):
        raise DistanceFormatError(f"distance of candidate {key!r} must be a number, got {value!r}")
    if isinstance(value, (Real, np.floating, np.integer)):
        d = float(value)
    elif isinstance(value, str):
        try:
            d = float(value)
        except ValueError:
            raise DistanceFormatError(
                f"distance of candidate {key!r} must be a number, got {value!r}"
            ) from None
    else:
        raise DistanceFormatError(f"distance of candidate {key!r} must be a number, got {value!r}")
    return d if math.isfinite(d) else math.nan


def _refuse_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise DistanceFormatError(f"candidate id {key!r} appears twice in the distances JSON")
        out[key] = value
    return out


def _decode(obj: Any) -> Any:
    """Bytes and JSON text -> Python objects; anything else as it is."""
    if isinstance(obj, (bytes, bytearray)):
        try:
            obj = obj.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise DistanceFormatError(f"distances are not UTF-8 text: {exc}") from None
    if not isinstance(obj, str):
        return obj
    try:
        return json.loads(obj, object_pairs_hook=_refuse_duplicate_keys)
    except DistanceFormatError:
        raise
    except RecursionError:
        raise DistanceFormatError("distances are nested too deeply to be read as JSON") from None
    except ValueError as exc:  # JSONDecodeError, and ints past Python's digit limit
        raise DistanceFormatError(f"distances are not valid JSON: {exc}") from None


def _unwrap(obj: Any) -> Any:
    """Peel ``{"distances": ...}`` wrappers (and JSON text inside them) off the vector."""
    for _ in range(MAX_WRAPPER_DEPTH + 1):
        obj = _decode(obj)
        if not isinstance(obj, Mapping):
            return obj
        key = next((k for k in DISTANCE_KEYS if k in obj), None)
        if key is None:
            return obj
        obj = obj[key]
    raise DistanceFormatError(
        f"distances are wrapped more than {MAX_WRAPPER_DEPTH} levels deep in {DISTANCE_KEYS} keys"
    )


def parse_distances(obj: Any, *, zero_is_last_key: bool = False) -> DistanceVector:
    """Read a distance vector from any supported shape (see the module docstring).

    ``zero_is_last_key`` follows the public Compass-Data layout, where the turn-around
    action (answer 0) is stored under the largest key: when id 0 is absent, the largest
    id is relabelled 0.
    """
    if isinstance(obj, DistanceVector):
        pairs = list(zip(obj.ids, obj.distances, strict=True))
    else:
        raw = _unwrap(obj)
        if isinstance(raw, Mapping):
            items = list(raw.items())
        elif isinstance(raw, np.ndarray):
            items = list(enumerate(raw.reshape(-1).tolist()))
        elif isinstance(raw, Sequence) and not isinstance(raw, str):
            items = list(enumerate(raw))
        else:
            raise DistanceFormatError(
                f"distances must be a mapping id -> metres or a list, got {type(raw).__name__}"
            )
        pairs = [(_to_id(k), _to_distance(v, k)) for k, v in items]
    ids = [i for i, _ in pairs]
    if len(set(ids)) != len(ids):
        raise DistanceFormatError(f"duplicate candidate ids in {sorted(ids)}")
    if zero_is_last_key and ids and TURN_AROUND_ID not in ids:
        last = max(ids)
        pairs = [(TURN_AROUND_ID if i == last else i, d) for i, d in pairs]
    pairs.sort(key=lambda p: p[0])
    return DistanceVector(tuple(i for i, _ in pairs), tuple(d for _, d in pairs))


def check_metres(vec: DistanceVector) -> DistanceVector:
    """A dataset's distance vector: at least one candidate, every feasible distance >= 0
    metres (a negative one is a labelling bug the rewards would silently rank)."""
    if not vec.ids:
        raise DistanceFormatError("distances are empty: a decision has at least one candidate")
    for i, d in zip(vec.ids, vec.distances, strict=True):
        if d < 0:
            raise DistanceFormatError(f"distance of candidate {i} is negative ({d:g} m); distances are metres >= 0")
    return vec


def encode_ground_truth(distances: Any, optimal_id: int | None = None) -> str:
    """The JSON a trainer's ground-truth column carries: ``{"distances": {"0": d, ...}}``
    plus ``"answer"`` when the optimal id is known. Infeasible entries become ``null``.

    EasyR1 passes only the ground-truth string to the reward, so the whole distance
    vector travels inside it; :func:`parse_distances` reads it back.
    """
    vec = parse_distances(distances)
    payload: dict[str, Any] = {
        "distances": {
            str(i): (d if math.isfinite(d) else None)
            for i, d in zip(vec.ids, vec.distances, strict=True)
        }
    }
    if optimal_id is not None:
        payload["answer"] = int(optimal_id)
    return json.dumps(payload)
