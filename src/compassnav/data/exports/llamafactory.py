"""``llamafactory``: LLaMA-Factory's sharegpt layout for SFT.

One json file of ``{"messages": [system, user, assistant], "images": [path]}`` rows, the
images beside it, and a ``dataset_info.json`` entry with ``formatting: sharegpt`` that
names the columns and role tags (pass the directory as ``dataset_dir`` and
``compassnav`` as ``dataset``). LLaMA-Factory needs one ``<image>`` tag per image and
user/assistant turns that alternate after an optional system turn; :func:`check`
enforces both after loading the json with ``datasets`` as LLaMA-Factory does.
"""

from __future__ import annotations

import json
from pathlib import Path

from compassnav.data.exports.common import (
    IMAGE_TAG,
    ExportError,
    check_tags,
    hf_datasets,
    safe_name,
    target_text,
)
from compassnav.data.schema import image_format
from compassnav.data.writer import iter_samples

DATASET_NAME = "compassnav"
DATASET_INFO = "dataset_info.json"
IMAGES_DIR = "images"
TAGS = {
    "role_tag": "role",
    "content_tag": "content",
    "user_tag": "user",
    "assistant_tag": "assistant",
    "system_tag": "system",
}


def write(data_dir: Path, out: Path) -> list[str]:
    (out / IMAGES_DIR).mkdir()
    rows = []
    for s in iter_samples(data_dir, verify=False):  # export() verified (unless --no-verify)
        rel = f"{IMAGES_DIR}/{safe_name(s.sample_id)}.{image_format(s.image) or 'png'}"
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
    data_file = f"{DATASET_NAME}.json"
    (out / data_file).write_text(json.dumps(rows, ensure_ascii=False))
    info = {
        DATASET_NAME: {
            "file_name": data_file,
            "formatting": "sharegpt",
            "columns": {"messages": "messages", "images": "images"},
            "tags": TAGS,
        }
    }
    (out / DATASET_INFO).write_text(json.dumps(info, indent=2))
    return [data_file, DATASET_INFO, f"{IMAGES_DIR}/"]


def check(out: Path) -> int:
    info = json.loads((out / DATASET_INFO).read_text())[DATASET_NAME]
    if info["formatting"] != "sharegpt":
        raise ExportError(f"{DATASET_INFO}: formatting must be sharegpt")
    hf = hf_datasets()
    data_file = out / info["file_name"]
    if hf is None:
        rows = json.loads(data_file.read_text())
    else:
        rows = hf.load_dataset("json", data_files=str(data_file), split="train")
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
        check_tags([m[tags["content_tag"]] for m in msgs], len(images), f"row {i}")
        for im in images:
            if not (out / im).is_file():
                raise ExportError(f"row {i}: image {im!r} missing")
    return len(rows)
