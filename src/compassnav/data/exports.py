"""Exports of a Compass-Data directory to the formats training frameworks read.

Each format is written the way its framework's loader expects it (FACTS.md, "The
paper's public code") and :func:`check_export` loads it back the same way: with
``datasets`` (parquet / json) where installed, plus the structural rule the framework
enforces on multimodal rows (one ``<image>`` tag per image). Prompts carry the system
text first and the user text after a blank line where a format has no system slot.

- ``hf``: parquet shards + dataset card, images decoded by ``datasets.Image``.
- ``llamafactory``: sharegpt ``messages`` + ``images`` json and ``dataset_info.json``.
- ``easyr1``: ``problem`` (with ``<image>``), ``images``, ``answer`` = JSON ground truth.
- ``verl``: ``prompt`` (chat), ``images``, ``reward_model.ground_truth``, ``extra_info``.
- ``compassnav-public``: the authors' schema (image, problem, solution,
  action_to_goal_dis with keys "1".."n" and action 0 under the last key, history).
  ``action_to_goal_dis`` is a JSON object string per row: a parquet struct would need
  one key set for the whole dataset, and padding a row with fewer candidates puts
  ``null`` under its last key, which the reward (``zero_is_last_key``) reads as action 0.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from compassnav.data.schema import HF_METADATA, RFTSample, SFTSample, image_format
from compassnav.data.writer import iter_samples, read_manifest, shard_paths
from compassnav.reward.distances import (
    TURN_AROUND_ID,
    DistanceFormatError,
    encode_ground_truth,
    parse_distances,
)

FORMATS = ("hf", "llamafactory", "easyr1", "verl", "compassnav-public")
IMAGE_TAG = "<image>"
DATASET_NAME = "compassnav"
NEAREST_TOL_M = 1e-9
"""Float slack (metres) when checking that an exported answer is the nearest candidate."""


PUBLIC_SCHEMA = pa.schema(
    [
        ("image", pa.struct([("bytes", pa.binary()), ("path", pa.string())])),
        ("problem", pa.string()),
        ("solution", pa.string()),
        ("action_to_goal_dis", pa.string()),  # JSON {"1": d, ..., "n": d_turn_around}
        ("history", pa.string()),
    ]
)


class ExportError(ValueError):
    """An export could not be written or does not load as its framework loads it."""


@dataclass(frozen=True)
class ExportReport:
    format: str
    out: Path
    rows: int
    files: list[str]


def ground_truth(s: RFTSample) -> str:
    """The reward's ground-truth JSON (``compassnav.reward.encode_ground_truth``): every
    candidate's distance keyed by id, plus the optimal id as ``answer``."""
    return encode_ground_truth(s.distances, s.optimal_id)


def _finite_or_none(d: float | None) -> float | None:
    return d if d is not None and math.isfinite(d) else None


def public_distances(s: RFTSample) -> dict[str, float | None]:
    """The authors' ``action_to_goal_dis``: keys "1".."n-1" for arrows, "n" for action 0
    (``None`` where unreachable), exactly ``n`` keys for a sample with ``n`` candidates."""
    n = len(s.candidates)
    by_id = {c.id: c.distance for c in s.candidates}
    out = {str(i): _finite_or_none(by_id[i]) for i in range(1, n)}
    out[str(n)] = _finite_or_none(by_id[TURN_AROUND_ID])
    return out


def public_distances_json(s: RFTSample) -> str:
    """:func:`public_distances` as the JSON string stored in the export's column."""
    return json.dumps(public_distances(s), allow_nan=False)


def flat_prompt(s: RFTSample) -> str:
    return f"{IMAGE_TAG}{s.system_prompt}\n\n{s.user_prompt}"


def target_text(s: RFTSample) -> str:
    """The SFT target: the teacher's text, or for RFT data the oracle's bare answer."""
    return s.response if isinstance(s, SFTSample) and s.response else f"<answer>{s.optimal_id}</answer>"


def _image_cell(data: bytes, name: str) -> dict[str, Any]:
    return {"bytes": data, "path": f"{name}.{image_format(data) or 'png'}"}


def _safe(sample_id: str) -> str:
    return sample_id.replace("/", "_").replace(":", "_")


def _prepare_out(out: Path, overwrite: bool, data_dir: Path) -> None:
    """Make ``out`` an empty directory; never one that holds or lies inside ``data_dir``
    (``--overwrite`` would delete the dataset being exported)."""
    src, dst = data_dir.resolve(), out.resolve()
    if dst == src or dst.is_relative_to(src) or src.is_relative_to(dst):
        raise ExportError(
            f"export directory {str(out)!r} overlaps the dataset {str(data_dir)!r}; choose a separate --out"
        )
    if out.exists() and not out.is_dir():
        raise ExportError(f"export path {str(out)!r} exists and is not a directory")
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise ExportError(f"export directory {str(out)!r} is not empty (pass --overwrite)")
        shutil.rmtree(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # e.g. a parent that is a file, or no permission
        raise ExportError(f"cannot create export directory {str(out)!r}: {exc}") from exc


def _write_parquet(
    rows: list[dict[str, Any]], path: Path, metadata: dict[bytes, bytes] | None = None, schema: pa.Schema | None = None
) -> None:
    table = pa.Table.from_pylist(rows, schema=schema)
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    pq.write_table(table, path, compression="zstd")


def _batches(data_dir: Path, size: int = 512) -> Iterator[list[RFTSample]]:
    batch: list[RFTSample] = []
    for s in iter_samples(data_dir):
        batch.append(s)
        if len(batch) >= size:
            yield batch
            batch = []
    if batch:
        yield batch


# ---------------------------------------------------------------- writers
def _export_hf(data_dir: Path, out: Path) -> list[str]:
    (out / "data").mkdir()
    paths = shard_paths(data_dir)
    files = []
    for i, p in enumerate(paths):
        table = pq.read_table(p)
        dist = [[c["distance"] for c in row] for row in table.column("candidates").to_pylist()]
        table = table.append_column("distances", pa.array(dist, type=pa.list_(pa.float64())))
        name = f"data/train-{i:05d}-of-{len(paths):05d}.parquet"
        pq.write_table(table, out / name, compression="zstd")
        files.append(name)
    manifest = read_manifest(data_dir)
    card = (
        "---\nconfigs:\n- config_name: default\n  data_files:\n  - split: train\n    path: data/train-*\n---\n"
        f"# Compass-Data ({manifest['kind']})\n\nGenerated by {manifest['generator_version']} with seed "
        f"{manifest['seed']}: {manifest['counts']['samples']} samples from {manifest['num_units']} episodes.\n"
    )
    (out / "README.md").write_text(card)
    return files + ["README.md"]


def _export_llamafactory(data_dir: Path, out: Path) -> list[str]:
    (out / "images").mkdir()
    rows = []
    for s in iter_samples(data_dir):
        rel = f"images/{_safe(s.sample_id)}.{image_format(s.image) or 'png'}"
        (out / rel).write_bytes(s.image)
        rows.append(
            {
                "messages": [
                    {"role": "system", "content": s.system_prompt},
                    {"role": "user", "content": f"{IMAGE_TAG}{s.user_prompt}"},
                    {"role": "assistant", "content": target_text(s)},
                ],
                "images": [rel],
            }
        )
    (out / f"{DATASET_NAME}.json").write_text(json.dumps(rows, ensure_ascii=False))
    info = {
        DATASET_NAME: {
            "file_name": f"{DATASET_NAME}.json",
            "formatting": "sharegpt",
            "columns": {"messages": "messages", "images": "images"},
            "tags": {
                "role_tag": "role",
                "content_tag": "content",
                "user_tag": "user",
                "assistant_tag": "assistant",
                "system_tag": "system",
            },
        }
    }
    (out / "dataset_info.json").write_text(json.dumps(info, indent=2))
    return [f"{DATASET_NAME}.json", "dataset_info.json", "images/"]


def _export_rows(data_dir: Path, out: Path, fmt: str) -> list[str]:
    files = []
    for i, batch in enumerate(_batches(data_dir)):
        rows = []
        for s in batch:
            img = _image_cell(s.image, _safe(s.sample_id))
            if fmt == "easyr1":
                rows.append({"problem": flat_prompt(s), "images": [img], "answer": ground_truth(s)})
            elif fmt == "verl":
                rows.append(
                    {
                        "data_source": f"compassnav/{s.task}",
                        "prompt": [
                            {"role": "system", "content": s.system_prompt},
                            {"role": "user", "content": f"{IMAGE_TAG}{s.user_prompt}"},
                        ],
                        "images": [img],
                        "ability": "navigation",
                        "reward_model": {"style": "rule", "ground_truth": ground_truth(s)},
                        "extra_info": {
                            "sample_id": s.sample_id,
                            "episode_id": s.episode_id,
                            "step": s.step,
                            "goal": s.goal,
                            "branch": s.provenance.branch,
                            "distances": json.dumps(s.distances),
                        },
                    }
                )
            else:
                rows.append(
                    {
                        "image": img,
                        "problem": flat_prompt(s),
                        "solution": f"<answer>{s.optimal_id}</answer>",
                        "action_to_goal_dis": public_distances_json(s),
                        "history": "",
                    }
                )
        name = f"train-{i:05d}.parquet"
        if fmt == "compassnav-public":
            _write_parquet(rows, out / name, HF_METADATA, PUBLIC_SCHEMA)
        else:
            _write_parquet(rows, out / name)
        files.append(name)
    return files


def export(data_dir: str | Path, fmt: str, out: str | Path, overwrite: bool = False) -> ExportReport:
    """Write ``data_dir`` as ``fmt`` under ``out`` and check it loads; returns what was written."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; expected one of {', '.join(FORMATS)}")
    data_dir, out = Path(data_dir), Path(out)
    manifest = read_manifest(data_dir)
    if manifest.get("status") != "complete":
        raise ExportError(f"{str(data_dir)!r} is an unfinished run ({manifest.get('status')}); resume it first")
    _prepare_out(out, overwrite, data_dir)
    if fmt == "hf":
        files = _export_hf(data_dir, out)
    elif fmt == "llamafactory":
        files = _export_llamafactory(data_dir, out)
    else:
        files = _export_rows(data_dir, out, fmt)
    rows = check_export(out, fmt)
    if rows != manifest["counts"]["samples"]:
        raise ExportError(f"export has {rows} rows but the dataset has {manifest['counts']['samples']}")
    return ExportReport(fmt, out, rows, files)


# ---------------------------------------------------------------- checks
def _load_parquet_rows(files: list[Path]) -> list[dict[str, Any]]:
    """Rows as ``datasets`` reads them (falls back to pyarrow where it is not installed)."""
    try:
        import datasets  # noqa: PLC0415
    except ImportError:
        return [r for f in files for r in pq.read_table(f).to_pylist()]
    ds = datasets.load_dataset("parquet", data_files=[str(f) for f in files], split="train")
    return [ds[i] for i in range(len(ds))]


def _check_tags(texts: list[str], n_images: int, where: str) -> None:
    tags = sum(t.count(IMAGE_TAG) for t in texts)
    if tags != n_images:
        raise ExportError(f"{where}: {tags} {IMAGE_TAG} tags but {n_images} images")


def _check_gt(text: str, where: str) -> None:
    """The reward must read the distance vector back, and the answer must be its argmin."""
    try:
        vec = parse_distances(text)
        answer = json.loads(text)["answer"]
    except (DistanceFormatError, KeyError, ValueError) as exc:
        raise ExportError(f"{where}: ground truth does not parse as a distance vector: {exc}") from exc
    feasible = {i: d for i, d in zip(vec.ids, vec.distances, strict=True) if d == d}
    if answer not in feasible or feasible[answer] > min(feasible.values()) + NEAREST_TOL_M:
        raise ExportError(f"{where}: ground-truth answer {answer} is not the nearest candidate")


def check_export(out: str | Path, fmt: str) -> int:
    """Load an export as its framework does, enforce its structural rules; return the row count."""
    out = Path(out)
    if fmt == "llamafactory":
        info = json.loads((out / "dataset_info.json").read_text())[DATASET_NAME]
        if info["formatting"] != "sharegpt":
            raise ExportError("dataset_info.json: formatting must be sharegpt")
        try:
            import datasets  # noqa: PLC0415

            rows = list(datasets.load_dataset("json", data_files=str(out / info["file_name"]), split="train"))
        except ImportError:
            rows = json.loads((out / info["file_name"]).read_text())
        tags = info["tags"]
        for i, row in enumerate(rows):
            msgs = row[info["columns"]["messages"]]
            if msgs and msgs[0][tags["role_tag"]] == tags["system_tag"]:
                msgs = msgs[1:]
            for j, m in enumerate(msgs):  # LLaMA-Factory drops rows whose roles do not alternate
                want = tags["user_tag"] if j % 2 == 0 else tags["assistant_tag"]
                if m[tags["role_tag"]] != want:
                    raise ExportError(f"row {i}: message {j} has role {m[tags['role_tag']]!r}, expected {want!r}")
            if len(msgs) % 2:
                raise ExportError(f"row {i}: odd number of turns")
            images = row[info["columns"]["images"]]
            _check_tags([m[tags["content_tag"]] for m in msgs], len(images), f"row {i}")
            for im in images:
                if not (out / im).is_file():
                    raise ExportError(f"row {i}: image {im!r} missing")
        return len(rows)
    if fmt == "hf":
        rows = _load_parquet_rows(sorted((out / "data").glob("train-*.parquet")))
        for i, row in enumerate(rows):
            if row["image"] is None or len(row["distances"]) != row["num_candidates"]:
                raise ExportError(f"hf row {i}: missing image or distance vector")
        return len(rows)
    rows = _load_parquet_rows(sorted(out.glob("train-*.parquet")))
    for i, row in enumerate(rows):
        where = f"{fmt} row {i}"
        if fmt == "easyr1":
            _check_tags([row["problem"]], len(row["images"]), where)
            _check_gt(row["answer"], where)
        elif fmt == "verl":
            _check_tags([m["content"] for m in row["prompt"]], len(row["images"]), where)
            _check_gt(row["reward_model"]["ground_truth"], where)
        else:
            _check_tags([row["problem"]], 1, where)
            _check_public_distances(row["action_to_goal_dis"], row["solution"], where)
    return len(rows)


def _check_public_distances(text: str, solution: str, where: str) -> None:
    """The row's own keys must be exactly "1".."n" (n = its candidate count, action 0
    under "n", possibly null), and the reward reading them with ``zero_is_last_key``
    must find the solution's answer nearest."""
    try:
        raw = json.loads(text)
        answer = int(solution.removeprefix("<answer>").removesuffix("</answer>"))
    except (TypeError, ValueError) as exc:
        raise ExportError(f"{where}: action_to_goal_dis / solution do not parse: {exc}") from exc
    if not isinstance(raw, dict) or not raw:
        raise ExportError(f"{where}: action_to_goal_dis must be a non-empty JSON object")
    n = len(raw)
    if set(raw) != {str(k) for k in range(1, n + 1)}:
        raise ExportError(f"{where}: action_to_goal_dis keys {sorted(raw)} are not exactly '1'..'{n}'")
    try:
        vec = parse_distances(raw, zero_is_last_key=True)
    except DistanceFormatError as exc:
        raise ExportError(f"{where}: action_to_goal_dis does not parse as a distance vector: {exc}") from exc
    chosen, feasible = vec.distance_of(answer), vec.feasible()
    if not math.isfinite(chosen) or chosen > min(feasible) + NEAREST_TOL_M:
        raise ExportError(f"{where}: solution {answer} is not the nearest action in action_to_goal_dis")
