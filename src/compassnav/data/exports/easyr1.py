"""``easyr1``: parquet rows for EasyR1's ``RLHFDataset`` (hiyouga/EasyR1 ``verl/utils/dataset.py``).

Columns: ``problem`` (system + user text behind one ``<image>``), ``images`` (one
image), ``answer`` (the reward's ground-truth JSON: every candidate's distance and the
optimal id). EasyR1 gives the reward only ``response``, ``response_length`` and
``ground_truth`` (= the ``answer`` column), hence the whole distance vector in the
answer. Train with ``data.train_files=<out>`` (EasyR1 loads a directory with
``load_dataset(<extension of its first file>, data_dir=<out>)``, so the directory holds
nothing but the parquet shards), ``data.prompt_key=problem``, ``data.answer_key=answer``,
``data.image_key=images`` and ``data.format_prompt=null``: the prompt is complete and
already carries its image tag, so a template that adds text or another ``<image>`` must
not wrap it.

Credits: the directory may hold nothing but the shards, so the attribution is in every
shard's schema metadata (:data:`~compassnav.data.exports.common.ATTRIBUTION_METADATA`)
and, as ``<out>.ATTRIBUTION.md``, beside the directory (:data:`CARD_INSIDE`).
"""

from __future__ import annotations

import os
from pathlib import Path

from compassnav.data.exports.common import (
    ExportError,
    attribution_metadata,
    batches,
    check_ground_truth,
    check_tags,
    ground_truth,
    hf_datasets,
    image_cell,
    image_list_metadata,
    load_parquet,
    tagged_prompt,
    write_parquet,
)
from compassnav.data.manifest import read_manifest

PROMPT_KEY, ANSWER_KEY, IMAGE_KEY = "problem", "answer", "images"
PARQUET = "parquet"
CARD_INSIDE = False
"""EasyR1 picks its loader by the first file it lists: no card inside, one beside."""


def write(data_dir: Path, out: Path) -> list[str]:
    files = []
    metadata = {**image_list_metadata(IMAGE_KEY), **attribution_metadata(read_manifest(data_dir))}
    for i, batch in enumerate(batches(data_dir)):
        rows = [{PROMPT_KEY: tagged_prompt(s), IMAGE_KEY: [image_cell(s)], ANSWER_KEY: ground_truth(s)} for s in batch]
        name = f"train-{i:05d}.{PARQUET}"
        write_parquet(rows, out / name, metadata=metadata)
        files.append(name)
    return files


def check(out: Path) -> int:
    """Load the directory as EasyR1 does and check tags and ground truths."""
    file_type = os.path.splitext(os.listdir(out)[0])[-1][1:]
    if file_type != PARQUET:
        raise ExportError(f"EasyR1 reads the first file of {str(out)!r} to pick the loader; found {file_type!r}")
    hf = hf_datasets()
    if hf is None:
        ds = load_parquet(sorted(out.glob(f"*.{PARQUET}")))
    else:
        ds = hf.load_dataset(file_type, data_dir=str(out), split="train")
    for i, row in enumerate(ds):
        check_tags([row[PROMPT_KEY]], len(row[IMAGE_KEY]), f"easyr1 row {i}")
        check_ground_truth(row[ANSWER_KEY], f"easyr1 row {i}")
    return len(ds)
