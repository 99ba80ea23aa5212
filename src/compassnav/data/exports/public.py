"""``compassnav-public``: the CompassNav authors' public RFT layout, loadable unchanged by
their training code (linengcs/CompassNav ``train/``, an EasyR1 fork).

One parquet file, ``train.parquet`` (their loader takes a file; a directory it would
open with ``load_from_disk``), with the columns

- ``image``: the overlaid observation, a ``datasets.Image`` (their loader wraps a single
  PIL image into a list: ``data.image_key=image``);
- ``problem``: system text, a blank line, user text, **without** an image tag: their
  format prompt ``<image> {{ content | trim }}`` (``examples/format_prompt/nav.jinja``)
  adds the one ``<image>``, so the rendered prompt has one image slot for one image;
- ``solution``: ``<answer>k</answer>``, the oracle's choice (``data.answer_key=solution``;
  their hybrid reward scores the response against the distances, not against this);
- ``action_to_goal_dis``: a parquet **struct** of float64 fields ``"1"`` .. ``"N"``, N the
  largest candidate count of any row, which ``datasets`` hands over as a dict (their
  loader iterates it with ``.items()``, which a JSON string cannot do, and an arrow map
  has no ``datasets`` type to load as);
- ``history``: ``""`` (their release builds prompts without history);
- ``num_candidates``: n, this row's candidate count (an extra column their loader passes
  through untouched), because the struct alone cannot tell a null turn-around from
  padding.

How a row with n candidates (arrows 1 .. n-1 and the turn-around, answer 0) fills the
struct, as the authors store it (answer 0 under the last key):

- ``"1"`` .. ``"n-1"``: the arrows' geodesic distances (m), ``null`` where unreachable;
- ``"n"``: the turn-around's distance, ``null`` where it is unreachable or not offered;
- ``"n+1"`` .. ``"N"``: ``null`` (padding to the dataset's struct).

Their loader drops every ``null`` (``{k: v for k, v in raw.items() if v is not None}``),
so the reward sees exactly the reachable candidates under their own ids. Their reward
then reads answer 0 as key ``len(mapping)``; compassnav's ``zero_is_last_key`` reads it
as the largest key. Both are right when every candidate is reachable. When the
turn-around is null it is gone after loading, and the largest remaining key is an
arrow: restore it with :func:`restore_turn_around` (from ``num_candidates``) before
scoring with compassnav's reward. When an arrow is null, their ``len`` reading shifts
answer 0 onto another key; the largest-key reading stays right.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa

from compassnav.data.exports.common import (
    IMAGE_TAG,
    NEAREST_TOL_M,
    ExportError,
    batches,
    check_tags,
    image_cell,
    load_parquet,
    oracle_answer,
    plain_prompt,
    write_parquet_stream,
)
from compassnav.data.manifest import read_shard, shard_paths
from compassnav.data.schema import HF_METADATA, RFTSample
from compassnav.reward.distances import TURN_AROUND_ID

FILE = "train.parquet"
DISTANCES = "action_to_goal_dis"
AUTHORS_FORMAT_PROMPT = "<image> {{ content | trim }}"
"""The authors' ``nav.jinja``, for the docs and :func:`render_authors_prompt`."""


def distance_keys(width: int) -> list[str]:
    return [str(k) for k in range(1, width + 1)]


def schema(width: int) -> pa.Schema:
    """The export's schema for a struct of ``width`` distance keys."""
    dist = pa.struct([(k, pa.float64()) for k in distance_keys(width)])
    fields = [
        ("image", pa.struct([("bytes", pa.binary()), ("path", pa.string())])),
        ("problem", pa.string()),
        ("solution", pa.string()),
        (DISTANCES, dist),
        ("history", pa.string()),
        ("num_candidates", pa.int32()),
    ]
    return pa.schema(fields, metadata=HF_METADATA)


def _finite_or_none(d: float | None) -> float | None:
    return d if d is not None and math.isfinite(d) else None


def public_distances(s: RFTSample, width: int) -> dict[str, float | None]:
    """``action_to_goal_dis`` of one sample in a struct of ``width`` keys (module docstring)."""
    n = len(s.candidates)
    by_id = {c.id: _finite_or_none(c.distance) for c in s.candidates}
    out: dict[str, float | None] = dict.fromkeys(distance_keys(width))
    out.update({str(i): by_id[i] for i in range(1, n)})
    out[str(n)] = by_id[TURN_AROUND_ID]
    return out


def restore_turn_around(mapping: Mapping[str, Any], num_candidates: int) -> dict[str, Any]:
    """The loaded mapping with key ``num_candidates`` (answer 0) put back as ``None`` if the
    loader dropped it, so ``parse_distances(..., zero_is_last_key=True)`` finds answer 0."""
    out = dict(mapping)
    out.setdefault(str(num_candidates), None)
    return out


def render_authors_prompt(problem: str) -> str:
    """``problem`` through the authors' format prompt (what their loader tokenises)."""
    return f"{IMAGE_TAG} {problem.strip()}"


def _width(data_dir: Path) -> int:
    counts = [max(read_shard(p, columns=["num_candidates"]).column(0).to_pylist(), default=0)
              for p in shard_paths(data_dir)]
    return max(counts, default=0)


def _rows(data_dir: Path, width: int) -> Iterator[list[dict[str, Any]]]:
    for batch in batches(data_dir):
        yield [
            {
                "image": image_cell(s),
                "problem": plain_prompt(s),
                "solution": oracle_answer(s),
                DISTANCES: public_distances(s, width),
                "history": "",
                "num_candidates": len(s.candidates),
            }
            for s in batch
        ]


def write(data_dir: Path, out: Path) -> list[str]:
    width = _width(data_dir)
    if width == 0:
        raise ExportError(f"{str(data_dir)!r} has no samples with candidates to export")
    write_parquet_stream(_rows(data_dir, width), out / FILE, schema=schema(width))
    return [FILE]


def _answer(solution: str, where: str) -> int:
    text = solution.removeprefix("<answer>").removesuffix("</answer>")
    if not text.isdigit():
        raise ExportError(f"{where}: solution {solution!r} is not <answer>k</answer>")
    return int(text)


def check_row(row: Mapping[str, Any], where: str) -> None:
    """One loaded row against the layout of the module docstring: one image slot after
    the authors' template, a mapping of keys "1".."N", nulls above n, and a solution
    that is the nearest reachable candidate (answer 0 under key n)."""
    check_tags([render_authors_prompt(row["problem"])], 1, where)
    if row["image"] is None:
        raise ExportError(f"{where}: no image")
    raw, n = row[DISTANCES], row["num_candidates"]
    if not isinstance(raw, Mapping):
        raise ExportError(f"{where}: {DISTANCES} loads as {type(raw).__name__}, not a mapping")
    if list(raw) != distance_keys(len(raw)) or not 1 <= n <= len(raw):
        raise ExportError(f"{where}: {DISTANCES} keys {list(raw)} are not '1'..'N' with N >= {n}")
    if any(raw[str(k)] is not None for k in range(n + 1, len(raw) + 1)):
        raise ExportError(f"{where}: keys above num_candidates={n} must be null")
    reachable = {int(k): v for k, v in raw.items() if v is not None}
    answer = _answer(row["solution"], where)
    chosen = reachable.get(n if answer == TURN_AROUND_ID else answer)
    if answer >= n or chosen is None or chosen > min(reachable.values()) + NEAREST_TOL_M:
        raise ExportError(f"{where}: solution {answer} is not the nearest action in {DISTANCES}")


def check(out: Path) -> int:
    """Load ``train.parquet`` as the authors' loader does (``load_dataset("parquet",
    data_files=<file>)``) and check every row with :func:`check_row`."""
    path = out / FILE
    if not path.is_file():
        raise ExportError(f"{str(out)!r} has no {FILE}")
    ds = load_parquet([path])
    for i, row in enumerate(ds):
        check_row(row, f"compassnav-public row {i}")
    return len(ds)
