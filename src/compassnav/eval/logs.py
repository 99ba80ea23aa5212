"""Per-step logs of one episode (like the authors' step logs): a JSON line per decision with
the prompt, the response, the chosen action and the Stop Agent's answer, the raw and
annotated frames as JPEG files beside it, and the downscaled frames of the episode video.

Everything lands in the episode's own folder (``RUN_DIR/episodes/<index>/``); a rerun of an
episode (``--resume`` after a kill) rewrites the folder from scratch.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from compassnav.eval.config import ArtifactConfig

STEPS_FILE = "steps.jsonl"


def fit_width(rgb: np.ndarray, width: int) -> Image.Image:
    """``rgb`` as an image no wider than ``width`` (aspect kept)."""
    img = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8))
    if img.width > width:
        img = img.resize((width, max(1, round(img.height * width / img.width))), Image.BILINEAR)
    return img


class StepLog:
    def __init__(self, folder: Path, cfg: ArtifactConfig) -> None:
        self.folder, self.cfg = folder, cfg
        if folder.exists():
            shutil.rmtree(folder)
        (folder / "frames").mkdir(parents=True)
        self.records: list[dict[str, Any]] = []
        self.video: list[np.ndarray] = []

    def frame(self, step: int, kind: str, rgb: np.ndarray) -> str | None:
        """Write a frame; its path relative to the episode folder (None when frames are off)."""
        if not self.cfg.frames:
            return None
        rel = f"frames/{step:03d}_{kind}.jpg"
        fit_width(rgb, self.cfg.frame_max_width).save(self.folder / rel, quality=self.cfg.jpeg_quality)
        return rel

    def video_frame(self, rgb: np.ndarray) -> None:
        if self.cfg.video:
            self.video.append(np.asarray(fit_width(rgb, self.cfg.video_width)))

    def record(self, rec: dict[str, Any]) -> None:
        if rec:
            self.records.append(rec)

    def write(self) -> None:
        text = "".join(json.dumps(r, ensure_ascii=False) + "\n" for r in self.records)
        (self.folder / STEPS_FILE).write_text(text, encoding="utf-8")
