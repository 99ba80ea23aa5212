"""Stop samples: the Stop Agent's question at one state, labelled by the oracle stop.

Why a row type of its own: a stop sample has no candidates, no distances and no optimal
id, so it is not an RFT sample, and the RFT shards must stay byte for byte what they were.
GenData therefore writes them to their own shard set (``stop-GGGGG-of-NNNNN.parquet``,
the same groups of units as the RFT shards, listed in the same manifest entries under
``stop_file`` / ``stop_sha256`` / ``stop_rows``). Every reader of RFT samples ignores them;
training reads them with :func:`compassnav.data.manifest.iter_stop_samples`.

The input is the Navigator's (:func:`~compassnav.decision.model_input.stop_model_input`:
the raw view, IIN beside the goal image, with the Appendix stop prompt); the label is
the oracle stop's answer for the state (:func:`~compassnav.rollout.stop_rule.oracle_stops`,
the rule of evaluation's oracle Stop Agent). Balancing (:func:`balance`) keeps every positive and a seeded
subset of the negatives of each unit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa

from compassnav.data.schema import (
    HF_METADATA,
    SCHEMA_VERSION,
    TASKS,
    Provenance,
    SampleError,
    image_format,
)
from compassnav.prompts.answers import CONTINUE_ANSWER, STOP_ANSWER
from compassnav.rollout.stop_rule import oracle_stops

STOP_KIND = "stop"
STOP_LABELS = (CONTINUE_ANSWER, STOP_ANSWER)
STOP_STREAM = 0x5709
"""Mixed into the balancing RNG's seed so it shares no stream with anything else seeded by
(seed, unit)."""


@dataclass
class StopSample:
    """One state as the Stop Agent is asked about it, with the oracle stop's answer."""

    sample_id: str
    episode_id: str
    scene_id: str
    step: int  # the decision index (a trajectory's end: one past its last decision)
    task: str
    goal: str
    image: bytes  # the raw view (IIN: view | goal composite), encoded
    label: int  # 1 = stop (within the success distance, a goal instance visible), 0 = continue
    goal_distance: float  # metres from the agent to the nearest goal view point
    system_prompt: str
    user_prompt: str
    prompt_version: str
    provenance: Provenance
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal_image: bytes | None = None

    @property
    def answer(self) -> str:
        """The completion the Stop Agent's parser reads (``<answer>1</answer>`` = stop)."""
        return f"<answer>{self.label}</answer>"

    def validate(self) -> None:
        where = f"stop sample {self.sample_id!r}"
        if not self.sample_id or self.task not in TASKS or not self.goal:
            raise SampleError(f"{where}: needs a sample_id, a task in {TASKS} and a goal")
        if not isinstance(self.image, bytes | bytearray) or image_format(bytes(self.image)) is None:
            raise SampleError(f"{where}: image must be encoded PNG or JPEG bytes")
        if self.label not in STOP_LABELS:
            raise SampleError(f"{where}: label must be 0 or 1, got {self.label!r}")
        if math.isnan(self.goal_distance) or self.goal_distance < 0:
            raise SampleError(f"{where}: goal_distance must be >= 0, got {self.goal_distance}")
        if not self.system_prompt or not self.user_prompt:
            raise SampleError(f"{where}: system_prompt and user_prompt must be non-empty")


def oracle_label(goal_distance: float, success_distance: float, instance_of: Callable[[], np.ndarray | None],
                 goal_object_ids: tuple[int, ...], min_goal_pixels: int) -> int:
    """The oracle stop's answer for a state (1 stop, 0 continue): the rule of evaluation's
    oracle Stop Agent (:func:`~compassnav.rollout.stop_rule.oracle_stops`). ``instance_of()``
    gives the frame's instance mask, read only within the success distance."""
    stop = oracle_stops(goal_distance, success_distance, instance_of, goal_object_ids, min_goal_pixels)
    return STOP_ANSWER if stop else CONTINUE_ANSWER


@dataclass(frozen=True)
class Balanced:
    """What :func:`balance` kept of one unit's stop samples."""

    samples: list[StopSample]
    positives: int
    negatives: int  # kept
    dropped_negatives: int


def balance(samples: list[StopSample], negatives_per_positive: float | None, seed: int, unit: int) -> Balanced:
    """Every positive and ``floor(negatives_per_positive * positives)`` negatives drawn without
    replacement by an RNG seeded with (seed, unit) (``None``: every negative), in their
    original order: a pure function of the unit, so resume and parallel runs agree."""
    pos = [i for i, s in enumerate(samples) if s.label == STOP_ANSWER]
    neg = [i for i, s in enumerate(samples) if s.label != STOP_ANSWER]
    if negatives_per_positive is None:
        keep_neg = neg
    else:
        k = min(len(neg), int(math.floor(negatives_per_positive * len(pos) + 1e-9)))
        rng = np.random.default_rng([int(seed), int(unit), STOP_STREAM])
        keep_neg = sorted(int(i) for i in rng.choice(neg, size=k, replace=False)) if k else []
    kept = sorted(pos + keep_neg)
    return Balanced([samples[i] for i in kept], len(pos), len(keep_neg), len(neg) - len(keep_neg))


# ---------------------------------------------------------------- arrow form
_IMAGE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
_PROVENANCE = pa.struct([("branch", pa.string()), ("parent_branch", pa.string()), ("branch_step", pa.int32()),
                         ("generator_version", pa.string()), ("seed", pa.int64()), ("unit", pa.int64())])
_COLUMNS = [
    ("sample_id", pa.string()), ("episode_id", pa.string()), ("scene_id", pa.string()), ("step", pa.int32()),
    ("task", pa.string()), ("goal", pa.string()), ("image", _IMAGE), ("goal_image", _IMAGE),
    ("label", pa.int32()), ("goal_distance", pa.float64()), ("system_prompt", pa.string()),
    ("user_prompt", pa.string()), ("prompt_version", pa.string()), ("pose", pa.list_(pa.float64(), 3)),
    ("provenance", _PROVENANCE),
]


def stop_arrow_schema() -> pa.Schema:
    meta = dict(HF_METADATA)
    meta[b"compassnav"] = json.dumps({"schema_version": SCHEMA_VERSION, "kind": STOP_KIND}).encode()
    return pa.schema(_COLUMNS, metadata=meta)


def _cell(data: bytes | None, name: str) -> dict[str, Any] | None:
    return None if data is None else {"bytes": bytes(data), "path": f"{name}.{image_format(bytes(data)) or 'bin'}"}


def stop_to_row(s: StopSample) -> dict[str, Any]:
    s.validate()
    p = s.provenance
    name = s.sample_id.replace("/", "_") + "_stop"
    return {
        "sample_id": s.sample_id, "episode_id": s.episode_id, "scene_id": s.scene_id, "step": int(s.step),
        "task": s.task, "goal": s.goal, "image": _cell(s.image, name), "goal_image": _cell(s.goal_image, name + "_goal"),
        "label": int(s.label), "goal_distance": float(s.goal_distance), "system_prompt": s.system_prompt,
        "user_prompt": s.user_prompt, "prompt_version": s.prompt_version, "pose": [float(v) for v in s.pose],
        "provenance": {"branch": p.branch, "parent_branch": p.parent_branch, "branch_step": p.branch_step,
                       "generator_version": p.generator_version, "seed": int(p.seed), "unit": int(p.unit)},
    }


def row_to_stop(row: dict[str, Any]) -> StopSample:
    try:
        p = row["provenance"]
        s = StopSample(
            sample_id=row["sample_id"], episode_id=row["episode_id"], scene_id=row["scene_id"], step=int(row["step"]),
            task=row["task"], goal=row["goal"], image=row["image"]["bytes"],
            goal_image=row["goal_image"]["bytes"] if row.get("goal_image") else None,
            label=int(row["label"]), goal_distance=float(row["goal_distance"]),
            system_prompt=row["system_prompt"], user_prompt=row["user_prompt"], prompt_version=row["prompt_version"],
            pose=tuple(float(v) for v in row["pose"]),
            provenance=Provenance(p["branch"], p["parent_branch"], p["branch_step"], p["generator_version"],
                                  int(p["seed"]), int(p["unit"])),
        )
    except (KeyError, TypeError, IndexError) as exc:
        raise SampleError(f"row {row.get('sample_id', '?')!r} is not a stop-sample row: missing or bad {exc}") from exc
    s.validate()
    return s


def stops_to_table(samples: list[StopSample]) -> pa.Table:
    return pa.Table.from_pylist([stop_to_row(s) for s in samples], schema=stop_arrow_schema())
