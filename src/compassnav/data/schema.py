"""The Compass-Data sample contract (docs/architecture.md, "Data contract") and its parquet form.

One RFT sample is one decision point: the overlaid observation, every candidate action
with its geodesic distance to the goal, the optimal id and the certainty g_t, the prompt,
and where the sample came from (episode, backtracking branch, generator version, seed).
An SFT sample shares that input side and adds the teacher's full
``<think>...</think><answer>k</answer>`` text.

The parquet layout stores images as ``struct<bytes, path>`` and tags those columns as
``datasets.Image`` in the schema metadata, so ``datasets.load_dataset("parquet", ...)``
decodes them to PIL images without this package installed. ``datasets`` itself is never
imported here (it is not a core dependency).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from typing import Any

import pyarrow as pa

SCHEMA_VERSION = "compass-data/1"
TASKS = ("objectnav", "iin")
IMAGE_MAGIC = {b"\x89PNG\r\n\x1a\n": "png", b"\xff\xd8\xff": "jpeg"}


class SampleError(ValueError):
    """A sample violates the data contract; the message names the sample and the field."""


@dataclass(frozen=True)
class CandidateRecord:
    """One candidate action at a decision point. ``id`` 0 is turn-around.

    ``distance`` is the geodesic distance (m) from the landing point to the nearest goal
    view point, None when unreachable (the reward drops such candidates).
    """

    id: int
    r: float
    theta: float
    landing: tuple[float, float]
    explored: bool
    distance: float | None


@dataclass(frozen=True)
class Provenance:
    """Where a sample comes from.

    ``branch`` names the trajectory in the episode's backtracking tree: ``"0"`` is the
    greedy run, ``"0.7"`` the branch that left it at step 7 with its second-best action,
    ``"0.7.3"`` a branch of that branch. ``unit`` is the work unit (episode index) that
    produced it, which is what resume and parallel generation key on.
    """

    branch: str
    parent_branch: str | None
    branch_step: int | None
    generator_version: str
    seed: int
    unit: int


@dataclass
class RFTSample:
    """One decision point with dense distance annotation (Compass-Data-RFT)."""

    sample_id: str
    episode_id: str
    scene_id: str
    step: int
    task: str
    goal: str
    image: bytes
    candidates: list[CandidateRecord]
    optimal_id: int
    certainty: float
    system_prompt: str
    user_prompt: str
    prompt_version: str
    provenance: Provenance
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal_image: bytes | None = None

    @property
    def trajectory_id(self) -> str:
        return f"{self.episode_id}/{self.provenance.branch}"

    @property
    def distances(self) -> list[float | None]:
        """Distances in candidate order (index = candidate id)."""
        return [c.distance for c in self.candidates]

    def validate(self) -> None:
        validate_sample(self)


@dataclass
class SFTSample(RFTSample):
    """An RFT sample plus the teacher's reasoning and answer (Compass-Data-SFT)."""

    response: str = ""
    teacher_model: str = ""


def image_format(data: bytes) -> str | None:
    """'png' / 'jpeg' from the magic bytes, None if neither."""
    for magic, name in IMAGE_MAGIC.items():
        if data.startswith(magic):
            return name
    return None


def _fail(sample: RFTSample, what: str) -> None:
    raise SampleError(f"sample {getattr(sample, 'sample_id', '?')!r}: {what}")


def validate_sample(s: RFTSample) -> None:
    """Check the data contract; raise :class:`SampleError` naming the broken field."""
    if not s.sample_id:
        _fail(s, "sample_id is empty")
    if s.task not in TASKS:
        _fail(s, f"task must be one of {TASKS}, got {s.task!r}")
    if not s.goal:
        _fail(s, "goal is empty")
    if not isinstance(s.image, bytes | bytearray) or image_format(bytes(s.image)) is None:
        _fail(s, "image must be encoded PNG or JPEG bytes")
    if s.task == "iin" and (s.goal_image is None or image_format(bytes(s.goal_image)) is None):
        _fail(s, "an iin sample needs goal_image as encoded PNG or JPEG bytes")
    if s.step < 0:
        _fail(s, f"step must be >= 0, got {s.step}")
    if not s.candidates:
        _fail(s, "candidates is empty")
    ids = [c.id for c in s.candidates]
    if ids != list(range(len(ids))):
        _fail(s, f"candidate ids must be 0..n-1 in order, got {ids}")
    for c in s.candidates:
        if c.distance is not None and (not math.isfinite(c.distance) or c.distance < 0):
            _fail(s, f"candidate {c.id} distance must be finite and >= 0 or None, got {c.distance}")
        if len(c.landing) != 2:
            _fail(s, f"candidate {c.id} landing must be (x, y)")
    reachable = [c for c in s.candidates if c.distance is not None]
    if not 0 <= s.optimal_id < len(s.candidates):
        _fail(s, f"optimal_id {s.optimal_id} is not a candidate id")
    if reachable:
        best = min(c.distance for c in reachable)  # type: ignore[type-var]
        got = s.candidates[s.optimal_id].distance
        if got is None or got > best + 1e-9:
            _fail(s, f"optimal_id {s.optimal_id} (distance {got}) is not the nearest candidate ({best})")
    if not (0.0 <= s.certainty <= 1.0) or math.isnan(s.certainty):
        _fail(s, f"certainty must lie in [0, 1], got {s.certainty}")
    if not s.system_prompt or not s.user_prompt:
        _fail(s, "system_prompt and user_prompt must be non-empty")
    if isinstance(s, SFTSample):
        if "<answer>" not in s.response or "</answer>" not in s.response:
            _fail(s, "an SFT response must contain <answer>k</answer>")


# ---------------------------------------------------------------- arrow schema
_IMAGE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
_CANDIDATE = pa.struct(
    [
        ("id", pa.int32()),
        ("r", pa.float64()),
        ("theta", pa.float64()),
        ("landing", pa.list_(pa.float64(), 2)),
        ("explored", pa.bool_()),
        ("distance", pa.float64()),
    ]
)
_PROVENANCE = pa.struct(
    [
        ("branch", pa.string()),
        ("parent_branch", pa.string()),
        ("branch_step", pa.int32()),
        ("generator_version", pa.string()),
        ("seed", pa.int64()),
        ("unit", pa.int64()),
    ]
)
_COMMON = [
    ("sample_id", pa.string()),
    ("episode_id", pa.string()),
    ("scene_id", pa.string()),
    ("step", pa.int32()),
    ("task", pa.string()),
    ("goal", pa.string()),
    ("image", _IMAGE),
    ("goal_image", _IMAGE),
    ("candidates", pa.list_(_CANDIDATE)),
    ("num_candidates", pa.int32()),
    ("optimal_id", pa.int32()),
    ("certainty", pa.float64()),
    ("system_prompt", pa.string()),
    ("user_prompt", pa.string()),
    ("prompt_version", pa.string()),
    ("pose", pa.list_(pa.float64(), 3)),
    ("provenance", _PROVENANCE),
]
_SFT_EXTRA = [("response", pa.string()), ("teacher_model", pa.string())]
# Only the image columns are described: datasets infers the rest from the arrow types.
HF_METADATA = {b"huggingface": json.dumps({"info": {"features": {"image": {"_type": "Image"}, "goal_image": {"_type": "Image"}}}}).encode()}


def arrow_schema(kind: str = "rft") -> pa.Schema:
    """The parquet schema of an ``rft`` or ``sft`` shard."""
    if kind not in ("rft", "sft"):
        raise ValueError(f"kind must be 'rft' or 'sft', got {kind!r}")
    cols = _COMMON + (_SFT_EXTRA if kind == "sft" else [])
    meta = dict(HF_METADATA)
    meta[b"compassnav"] = json.dumps({"schema_version": SCHEMA_VERSION, "kind": kind}).encode()
    return pa.schema(cols, metadata=meta)


def _image_cell(data: bytes | None, name: str) -> dict[str, Any] | None:
    if data is None:
        return None
    ext = image_format(bytes(data)) or "bin"
    return {"bytes": bytes(data), "path": f"{name}.{ext}"}


def sample_to_row(s: RFTSample) -> dict[str, Any]:
    """A validated sample as one arrow row (dict of python values)."""
    validate_sample(s)
    p = s.provenance
    row: dict[str, Any] = {
        "sample_id": s.sample_id,
        "episode_id": s.episode_id,
        "scene_id": s.scene_id,
        "step": int(s.step),
        "task": s.task,
        "goal": s.goal,
        "image": _image_cell(s.image, s.sample_id.replace("/", "_")),
        "goal_image": _image_cell(s.goal_image, s.sample_id.replace("/", "_") + "_goal"),
        "candidates": [
            {
                "id": int(c.id),
                "r": float(c.r),
                "theta": float(c.theta),
                "landing": [float(c.landing[0]), float(c.landing[1])],
                "explored": bool(c.explored),
                "distance": None if c.distance is None else float(c.distance),
            }
            for c in s.candidates
        ],
        "num_candidates": len(s.candidates),
        "optimal_id": int(s.optimal_id),
        "certainty": float(s.certainty),
        "system_prompt": s.system_prompt,
        "user_prompt": s.user_prompt,
        "prompt_version": s.prompt_version,
        "pose": [float(v) for v in s.pose],
        "provenance": {
            "branch": p.branch,
            "parent_branch": p.parent_branch,
            "branch_step": p.branch_step,
            "generator_version": p.generator_version,
            "seed": int(p.seed),
            "unit": int(p.unit),
        },
    }
    if isinstance(s, SFTSample):
        row["response"] = s.response
        row["teacher_model"] = s.teacher_model
    return row


def _image_bytes(cell: Any) -> bytes | None:
    if cell is None:
        return None
    if isinstance(cell, dict):
        return cell.get("bytes")
    if isinstance(cell, bytes):
        return cell
    raise SampleError(f"cannot read image cell of type {type(cell).__name__}")


def row_to_sample(row: dict[str, Any]) -> RFTSample:
    """Inverse of :func:`sample_to_row`; returns an SFTSample when ``response`` is present."""
    try:
        cands = [
            CandidateRecord(
                id=int(c["id"]),
                r=float(c["r"]),
                theta=float(c["theta"]),
                landing=(float(c["landing"][0]), float(c["landing"][1])),
                explored=bool(c["explored"]),
                distance=None if c["distance"] is None else float(c["distance"]),
            )
            for c in row["candidates"]
        ]
        p = row["provenance"]
        kwargs: dict[str, Any] = dict(
            sample_id=row["sample_id"],
            episode_id=row["episode_id"],
            scene_id=row["scene_id"],
            step=int(row["step"]),
            task=row["task"],
            goal=row["goal"],
            image=_image_bytes(row["image"]),
            goal_image=_image_bytes(row.get("goal_image")),
            candidates=cands,
            optimal_id=int(row["optimal_id"]),
            certainty=float(row["certainty"]),
            system_prompt=row["system_prompt"],
            user_prompt=row["user_prompt"],
            prompt_version=row["prompt_version"],
            pose=tuple(float(v) for v in row["pose"]),
            provenance=Provenance(
                branch=p["branch"],
                parent_branch=p["parent_branch"],
                branch_step=p["branch_step"],
                generator_version=p["generator_version"],
                seed=int(p["seed"]),
                unit=int(p["unit"]),
            ),
        )
    except (KeyError, TypeError, IndexError) as exc:
        raise SampleError(f"row {row.get('sample_id', '?')!r} is not a Compass-Data row: missing or bad {exc}") from exc
    if row.get("response") is not None:
        sample: RFTSample = SFTSample(**kwargs, response=row["response"], teacher_model=row.get("teacher_model") or "")
    else:
        sample = RFTSample(**kwargs)
    validate_sample(sample)
    return sample


def samples_to_table(samples: list[RFTSample], kind: str = "rft") -> pa.Table:
    """Samples -> arrow table with :func:`arrow_schema` (validated, order kept)."""
    rows = [sample_to_row(s) for s in samples]
    schema = arrow_schema(kind)
    if kind == "rft":
        for r in rows:
            r.pop("response", None)
            r.pop("teacher_model", None)
    return pa.Table.from_pylist(rows, schema=schema)


def sample_field_names() -> list[str]:
    return [f.name for f in fields(SFTSample)]


__all__ = [
    "CandidateRecord",
    "Provenance",
    "RFTSample",
    "SFTSample",
    "SampleError",
    "SCHEMA_VERSION",
    "arrow_schema",
    "sample_to_row",
    "row_to_sample",
    "samples_to_table",
    "validate_sample",
    "image_format",
]
