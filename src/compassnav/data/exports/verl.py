"""``verl``: parquet rows in verl's RL schema (volcengine/verl ``verl/utils/dataset/rl_dataset.py``).

``data_source``, ``prompt`` (chat messages; the user message carries the one
``<image>`` that ``RLHFDataset._build_messages`` replaces by the image), ``images``,
``ability``, ``reward_model`` (``style: rule``, ``ground_truth`` = the reward's JSON) and
``extra_info`` (provenance, and ``distances`` which
:mod:`compassnav.reward.adapters.verl` prefers over the ground truth). verl's reward
managers call ``compute_score(data_source, solution_str, ground_truth, extra_info)``
with exactly these columns. Images are tagged ``datasets.Image`` so verl receives PIL
images.

One file, ``train.parquet``: verl's ``data.train_files`` takes parquet *files* (each
read with ``load_dataset("parquet", data_files=file)["train"]``, then concatenated),
so ``data.train_files=<out>/train.parquet`` is the whole dataset.
"""

from __future__ import annotations

import json
from pathlib import Path

from compassnav.data.exports.common import (
    IMAGE_TAG,
    batches,
    check_ground_truth,
    check_tags,
    ground_truth,
    hf_datasets,
    image_cell,
    image_list_metadata,
    load_parquet,
    write_parquet_stream,
)
from compassnav.data.schema import RFTSample

FILE = "train.parquet"
IMAGE_KEY = "images"
ABILITY = "navigation"


def row(s: RFTSample) -> dict:
    return {
        "data_source": f"compassnav/{s.task}",
        "prompt": [
            {"role": "system", "content": s.system_prompt},
            {"role": "user", "content": f"{IMAGE_TAG}{s.user_prompt}"},
        ],
        IMAGE_KEY: [image_cell(s)],
        "ability": ABILITY,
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


def write(data_dir: Path, out: Path) -> list[str]:
    rows = ([row(s) for s in batch] for batch in batches(data_dir))
    write_parquet_stream(rows, out / FILE, metadata=image_list_metadata(IMAGE_KEY))
    return [FILE]


def check(out: Path) -> int:
    """Read ``train.parquet`` as verl's ``RLHFDataset._read_files_and_tokenize`` does."""
    hf = hf_datasets()
    if hf is None:
        ds = load_parquet([out / FILE])
    else:
        ds = hf.concatenate_datasets([hf.load_dataset("parquet", data_files=str(out / FILE))["train"]])
    for i, r in enumerate(ds):
        check_tags([m["content"] for m in r["prompt"]], len(r[IMAGE_KEY]), f"verl row {i}")
        check_ground_truth(r["reward_model"]["ground_truth"], f"verl row {i}")
    return len(ds)
