"""Compass-Data filters (paper Appendix C.2): unusable goal images and looping episodes.

The authors used CLIP to drop trajectories whose goal image was "blurry or semantically
unclear" and rules to drop agents "stuck in repetitive loops (e.g. constant turning)".
Our simulator knows the ground truth, so the goal-image test is measurable without a
model: the goal instance's mask must cover enough of the frame and the frame must be
sharp (variance of the Laplacian). A CLIP scorer is available on top when open_clip and
*local* weights are present; nothing is ever downloaded. Every rejection is counted
under a named reason and the counts go into the manifest.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import Field

from compassnav.config import StrictModel


class FilterConfig(StrictModel):
    goal_min_coverage: float = Field(
        0.02, ge=0.0, le=1.0, description="IIN: least fraction of goal-image pixels on the goal instance"
    )
    goal_min_sharpness: float = Field(
        20.0, ge=0.0, description="IIN: least variance of the Laplacian of the goal image (grey levels^2)"
    )
    clip_weights: str | None = Field(None, description="local open_clip checkpoint; None = no CLIP filter")
    clip_model: str = Field("ViT-B-32", description="open_clip architecture of clip_weights")
    clip_min_score: float = Field(0.22, description="least cosine similarity of image and 'a photo of a {goal}'")
    loop_cell_m: float = Field(0.5, gt=0.0, description="cell size for the repeated-cell test, metres")
    loop_max_visits: int = Field(
        6, ge=2, description="a trajectory whose decision points fall this often in one cell loops"
    )
    loop_max_stationary: int = Field(
        4, ge=1, description="this many consecutive decisions that move < loop_min_move = turning in place"
    )
    loop_min_move: float = Field(0.1, ge=0.0, description="metres a decision must move to count as moving")


@dataclass(frozen=True)
class FilterVerdict:
    keep: bool
    reason: str | None = None  # counter name when rejected
    value: float = 0.0


def laplacian_variance(rgb: np.ndarray) -> float:
    """Variance of the 4-neighbour Laplacian of the grey image (the usual blur measure)."""
    img = np.asarray(rgb, dtype=np.float64)
    grey = img @ np.array([0.299, 0.587, 0.114]) if img.ndim == 3 else img
    lap = (
        grey[:-2, 1:-1] + grey[2:, 1:-1] + grey[1:-1, :-2] + grey[1:-1, 2:] - 4.0 * grey[1:-1, 1:-1]
    )
    return float(lap.var()) if lap.size else 0.0


def mask_coverage(instance: np.ndarray, goal_ids: tuple[int, ...] | list[int]) -> float:
    """Fraction of pixels whose instance id is one of ``goal_ids``."""
    inst = np.asarray(instance)
    if inst.size == 0:
        return 0.0
    return float(np.isin(inst, np.asarray(list(goal_ids), dtype=inst.dtype)).mean())


class ClipScorer:
    """Cosine similarity between an image and "a photo of a {goal}" with local open_clip
    weights. Raises a clear error where open_clip or the weights are missing."""

    def __init__(self, weights: str, model: str = "ViT-B-32") -> None:
        if not Path(weights).is_file():
            raise FileNotFoundError(f"CLIP weights {weights!r} not found (they are never downloaded)")
        try:
            import open_clip  # noqa: PLC0415
            import torch  # noqa: PLC0415
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise RuntimeError("the CLIP goal-image filter needs open_clip and torch installed") from exc
        self._torch = torch
        self._model, _, self._preprocess = open_clip.create_model_and_transforms(model, pretrained=weights)
        self._model.eval()
        self._tokenizer = open_clip.get_tokenizer(model)

    def score(self, rgb: np.ndarray, goal: str) -> float:  # pragma: no cover - needs weights
        from PIL import Image  # noqa: PLC0415

        torch = self._torch
        with torch.no_grad():
            image = self._preprocess(Image.fromarray(np.asarray(rgb, dtype=np.uint8))).unsqueeze(0)
            text = self._tokenizer([f"a photo of a {goal}"])
            a = self._model.encode_image(image)
            b = self._model.encode_text(text)
            a = a / a.norm(dim=-1, keepdim=True)
            b = b / b.norm(dim=-1, keepdim=True)
            return float((a * b).sum())


class GoalImageFilter:
    """Accepts an IIN goal image if the goal shows clearly: coverage, sharpness, CLIP."""

    def __init__(self, config: FilterConfig) -> None:
        self.config = config
        self.clip = ClipScorer(config.clip_weights, config.clip_model) if config.clip_weights else None

    def check(self, rgb: np.ndarray, instance: np.ndarray, goal_ids: tuple[int, ...], goal: str) -> FilterVerdict:
        cov = mask_coverage(instance, goal_ids)
        if cov < self.config.goal_min_coverage:
            return FilterVerdict(False, "goal_image_coverage", cov)
        sharp = laplacian_variance(rgb)
        if sharp < self.config.goal_min_sharpness:
            return FilterVerdict(False, "goal_image_blur", sharp)
        if self.clip is not None:
            s = self.clip.score(rgb, goal)
            if s < self.config.clip_min_score:
                return FilterVerdict(False, "goal_image_clip", s)
        return FilterVerdict(True, None, cov)


def loop_check(positions: np.ndarray, moved: np.ndarray, config: FilterConfig) -> FilterVerdict:
    """Reject a trajectory stuck in a loop.

    ``positions`` (N, 2) are the agent positions at its N decision points, ``moved`` (N,)
    the metres each decision's action actually travelled. Two rules: some cell of
    ``loop_cell_m`` holds ``loop_max_visits`` or more decision points (circling), or
    ``loop_max_stationary`` consecutive decisions barely move (turning in place).
    """
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    mv = np.asarray(moved, dtype=np.float64).reshape(-1)
    if len(pos):
        cells = np.floor(pos / config.loop_cell_m).astype(np.int64)
        _, counts = np.unique(cells, axis=0, return_counts=True)
        worst = int(counts.max())
        if worst >= config.loop_max_visits:
            return FilterVerdict(False, "loop_repeated_cells", float(worst))
    run = best = 0
    for m in mv:
        run = run + 1 if m < config.loop_min_move else 0
        best = max(best, run)
    if best >= config.loop_max_stationary:
        return FilterVerdict(False, "loop_turning_in_place", float(best))
    return FilterVerdict(True, None, 0.0)
