"""What every export format shares: errors, the output directory, parquet I/O, checks.

Each format module writes rows the way its framework's loader reads them and loads them
back the same way; the pieces they have in common live here so each format module reads
as the framework's layout and nothing else.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from compassnav.data.schema import RFTSample, SFTSample, image_format
from compassnav.data.writer import iter_samples
from compassnav.reward.distances import (
    DistanceFormatError,
    check_metres,
    encode_ground_truth,
    parse_distances,
)

IMAGE_TAG = "<image>"
"""The image placeholder LLaMA-Factory, EasyR1 and verl split prompts on: one per image."""

ROW_BATCH = 512
"""Rows held in memory before a parquet row group is written (images dominate the size)."""

NEAREST_TOL_M = 1e-9
"""Float slack (metres) when checking that an exported answer is the nearest candidate."""

PARQUET_COMPRESSION = "zstd"


class ExportError(ValueError):
    """An export could not be written or does not load as its framework loads it."""


@dataclass(frozen=True)
class ExportReport:
    """What :func:`compassnav.data.exports.export` wrote: format, directory, rows, files."""

    format: str
    out: Path
    rows: int
    files: list[str]


# ---------------------------------------------------------------- sample -> text
def ground_truth(s: RFTSample) -> str:
    """The reward's ground-truth JSON (``compassnav.reward.encode_ground_truth``): every
    candidate's distance keyed by id, plus the optimal id as ``answer``. EasyR1 hands
    the reward nothing but this string, so the whole vector travels inside it."""
    return encode_ground_truth(s.distances, s.optimal_id)


def plain_prompt(s: RFTSample) -> str:
    """System text, a blank line, user text: for formats with no system slot."""
    return f"{s.system_prompt}\n\n{s.user_prompt}"


def tagged_prompt(s: RFTSample) -> str:
    """:func:`plain_prompt` behind the one image tag (the image comes first, as the
    authors' ``<image> {{ content }}`` template places it)."""
    return f"{IMAGE_TAG}{plain_prompt(s)}"


def oracle_answer(s: RFTSample) -> str:
    return f"<answer>{s.optimal_id}</answer>"


def target_text(s: RFTSample) -> str:
    """The SFT target: the teacher's text, or for RFT data the oracle's bare answer."""
    return s.response if isinstance(s, SFTSample) and s.response else oracle_answer(s)


def image_cell(s: RFTSample) -> dict[str, Any]:
    """A ``datasets.Image`` cell (``struct<bytes, path>``) named after the sample."""
    return {"bytes": s.image, "path": f"{safe_name(s.sample_id)}.{image_format(s.image) or 'png'}"}


def safe_name(sample_id: str) -> str:
    """A sample id usable as a file name (ids hold ``/`` and ``:``)."""
    return sample_id.replace("/", "_").replace(":", "_")


# ---------------------------------------------------------------- files
def batches(data_dir: Path, size: int = ROW_BATCH) -> Iterator[list[RFTSample]]:
    """The dataset's samples in unit order, ``size`` at a time."""
    batch: list[RFTSample] = []
    for s in iter_samples(data_dir, verify=False):  # export() verified (unless --no-verify)
        batch.append(s)
        if len(batch) >= size:
            yield batch
            batch = []
    if batch:
        yield batch


def image_list_metadata(column: str) -> dict[bytes, bytes]:
    """Schema metadata tagging ``column`` (a list of image cells) as a list of
    ``datasets.Image``, so ``datasets`` hands the loaders PIL images: verl's
    ``process_image`` accepts a PIL image but not a raw ``{bytes, path}`` dict. The
    list-literal spelling is the one ``datasets`` 3.x writes and 4.x+ still reads."""
    features = {column: [{"_type": "Image"}]}
    return {b"huggingface": json.dumps({"info": {"features": features}}).encode()}


def write_parquet(
    rows: list[dict[str, Any]], path: Path, schema: pa.Schema | None = None, metadata: dict[bytes, bytes] | None = None
) -> None:
    table = pa.Table.from_pylist(rows, schema=schema)
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    pq.write_table(table, path, compression=PARQUET_COMPRESSION)


def write_parquet_stream(
    row_batches: Iterable[list[dict[str, Any]]],
    path: Path,
    schema: pa.Schema | None = None,
    metadata: dict[bytes, bytes] | None = None,
) -> None:
    """One parquet file from many row batches (one row group each), memory bounded:
    for loaders that take files, not a directory. Without ``schema`` the first batch's
    inferred schema holds for the file."""
    writer: pq.ParquetWriter | None = None
    try:
        for rows in row_batches:
            table = pa.Table.from_pylist(rows, schema=schema)
            if writer is None:
                schema = table.schema.with_metadata({**(table.schema.metadata or {}), **(metadata or {})})
                writer = pq.ParquetWriter(path, schema, compression=PARQUET_COMPRESSION)
            writer.write_table(table.cast(schema))
    finally:
        if writer is not None:
            writer.close()
    if writer is None:
        raise ExportError("nothing to export: the dataset has no samples")


def hf_datasets() -> ModuleType | None:
    """The ``datasets`` library, or None: it is a dev / train dependency, not a core one,
    so an export still writes and gets a structural check (via pyarrow) without it."""
    try:
        import datasets  # noqa: PLC0415
    except ImportError:
        return None
    return datasets


def load_parquet(files: list[Path]) -> list[dict[str, Any]]:
    """Rows as ``datasets.load_dataset("parquet", data_files=...)`` reads them (what the
    frameworks do), images decoded to PIL; pyarrow rows where ``datasets`` is absent."""
    if not files:
        raise ExportError("export holds no parquet files")
    ds = hf_datasets()
    if ds is None:
        return [r for f in files for r in pq.read_table(f).to_pylist()]
    return list(ds.load_dataset("parquet", data_files=[str(f) for f in files], split="train"))


# ---------------------------------------------------------------- checks
def check_tags(texts: list[str], n_images: int, where: str) -> None:
    """Exactly one image tag per image: the frameworks split prompts on the tag and
    fail (or silently drop an image) when the counts differ."""
    tags = sum(t.count(IMAGE_TAG) for t in texts)
    if tags != n_images:
        raise ExportError(f"{where}: {tags} {IMAGE_TAG} tags but {n_images} images")


def check_ground_truth(text: str, where: str) -> None:
    """The reward must read the distance vector back, and the answer must be its argmin."""
    try:
        vec = check_metres(parse_distances(text))
        answer = json.loads(text)["answer"]
    except (DistanceFormatError, KeyError, ValueError) as exc:
        raise ExportError(f"{where}: ground truth does not parse as a distance vector: {exc}") from exc
    feasible = {i: d for i, d in zip(vec.ids, vec.distances, strict=True) if d == d}
    if answer not in feasible or feasible[answer] > min(feasible.values()) + NEAREST_TOL_M:
        raise ExportError(f"{where}: ground-truth answer {answer} is not the nearest candidate")
