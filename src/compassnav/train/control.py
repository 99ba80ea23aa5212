"""A control task whose answer only the image holds: does the image reach the model?

Every sample has the same prompt and the overlay's look (red arrows from the agent's
foot to white numbered discs with a red rim, the paper's visual prompt); exactly one
disc is drawn in the "chosen" green and the answer is its id, ``<answer>k</answer>``.
Nothing in the text tells the ids apart, so a model that beats ``1 / positions`` on
held-out images reads the image. Backgrounds are seeded smooth colour fields with
noise, different for every sample, so the task cannot be solved by memorising pixels.

``layout: fixed`` puts disc ``k`` at the same place in every image (a spatial task: the
easiest thing the view can teach); ``layout: shuffled`` permutes the ids over the places,
so the model must read the digit in the green disc (the skill navigation needs).

The samples are written as a Compass-Data-RFT directory (the real
:class:`~compassnav.data.writer.DatasetWriter`): the green id has distance 1 m, the
others 5 m, so ``train sft --set target=action-only`` learns the green id and
``train evaluate``'s top-1 agreement is the control's accuracy, with no special path.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from compassnav.config import StrictModel

CONTROL_SYSTEM = "You are a robot. The image shows numbered actions; one disc is green."
CONTROL_USER = "Which action has the green disc? Reply <answer>k</answer>."
NEAR_M, FAR_M = 1.0, 5.0  # distances of the green id and the others: top-1 = accuracy
TRAIN_SEED_OFFSET, HELDOUT_SEED_OFFSET = 0, 7_919  # held-out images never repeat a train seed


class ControlData(StrictModel):
    """What the control images look like (a documented study setting, not the paper's)."""

    positions: int = Field(5, ge=2, le=9, description="discs 1..positions; the answer is one of them")
    layout: Literal["fixed", "shuffled", "ordered"] = Field(
        "fixed", description="fixed: disc k always at place k; shuffled: ids permuted, read the digit; ordered: "
        "the navigation overlay's numbering, n discs (min_discs..positions, default 2..) at random places, "
        "ids 1..n from left to right: read the digit or count from the left")
    width: int = Field(448, ge=56, description="image width in pixels (before the processor's resize)")
    height: int = Field(252, ge=56)
    disc_radius: float = Field(0.09, gt=0.0, lt=0.5, description="disc radius as a fraction of the height")
    noise: float = Field(12.0, ge=0.0, description="std of the per-pixel noise on the background (0-255)")
    background: Literal["fields", "plain", "grey"] = Field(
        "fields", description="fields: a smooth random colour field per image; plain: one random colour per "
        "image; grey: the same mid grey in every image (curriculum: the image tokens' mean then holds the disc)")
    min_discs: int | None = Field(
        None, ge=1, description="curriculum: each image draws between min_discs and positions discs (uniform; "
        "the green one and random others, at their places); null: all positions. Held-out sets draw all")
    max_discs: int | None = Field(None, ge=1, description="curriculum: at most this many discs; null: positions")
    system_prompt: str = CONTROL_SYSTEM
    user_prompt: str = CONTROL_USER


def disc_places(cfg: ControlData) -> list[tuple[int, int]]:
    """Centres of the ``positions`` discs: an arc across the upper half, like arrow tips
    on the floor ahead, each fully inside the image."""
    rad = int(round(cfg.disc_radius * cfg.height))
    out = []
    for k in range(cfg.positions):
        a = math.pi * (k + 0.5) / cfg.positions  # left to right
        x = cfg.width / 2 - math.cos(a) * (cfg.width / 2 - 2 * rad)
        y = cfg.height * 0.62 - math.sin(a) * cfg.height * 0.35
        out.append((int(round(x)), int(round(min(max(y, 1.5 * rad), cfg.height - 1.5 * rad)))))
    return out


def _background(rng: np.random.Generator, cfg: ControlData) -> np.ndarray:
    import cv2

    coarse = rng.uniform(40, 200, (4, 6, 3) if cfg.background == "fields" else (1, 1, 3)).astype(np.float32)
    if cfg.background == "grey":
        coarse[:] = 128.0
    img = cv2.resize(coarse, (cfg.width, cfg.height), interpolation=cv2.INTER_CUBIC)
    img += rng.normal(0.0, cfg.noise, img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def control_image(rng: np.random.Generator, cfg: ControlData, ids_at: list[int | None], green: int) -> np.ndarray:
    """RGB image: a background, an arrow and a numbered disc per place (none where the id
    is ``None``), ``green`` in green."""
    import cv2

    from compassnav.decision.overlay import BLACK, GREEN, RED, WHITE, arrow_foot, draw_text

    img = _background(rng, cfg)
    h, w = img.shape[:2]
    rad = max(6, int(round(cfg.disc_radius * h)))
    rim = max(1, rad // 8)
    foot = arrow_foot(w, h)
    places = disc_places(cfg)
    drawn = [(cid, centre) for cid, centre in zip(ids_at, places, strict=True) if cid is not None]
    for _, centre in drawn:
        cv2.line(img, foot, centre, RED, max(2, rad // 5), lineType=cv2.LINE_AA)
    for cid, centre in drawn:
        cv2.circle(img, centre, rad, GREEN if cid == green else WHITE, -1, lineType=cv2.LINE_AA)
        cv2.circle(img, centre, rad, RED, rim, lineType=cv2.LINE_AA)
        draw_text(img, str(cid), centre, int(rad * 1.25), BLACK)
    return img


def _png(rgb: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


def control_sample(i: int, seed: int, cfg: ControlData):
    """Sample ``i`` of the set with ``seed``: the green id is uniform over 1..positions
    (``ordered``: over the 1..n discs drawn)."""
    rng = np.random.default_rng([seed, i])
    ids = list(range(1, cfg.positions + 1))
    if cfg.layout == "ordered":
        return _sample(i, seed, rng, cfg, *_ordered(rng, cfg))
    ids_at = list(rng.permutation(ids)) if cfg.layout == "shuffled" else ids
    ids_at = [int(k) for k in ids_at]
    green = int(rng.integers(1, cfg.positions + 1))
    lo, hi = cfg.min_discs or cfg.positions, min(cfg.max_discs or cfg.positions, cfg.positions)
    if min(lo, hi) < cfg.positions:
        # the green disc and n - 1 random others; drawn after the layout, so the default keeps the old images
        n = int(rng.integers(min(lo, hi), hi + 1))
        others = [k for k in ids if k != green]
        keep = {green, *(int(k) for k in rng.choice(others, n - 1, replace=False))}
        ids_at = [k if k in keep else None for k in ids_at]
    return _sample(i, seed, rng, cfg, ids_at, green)


def _ordered(rng: np.random.Generator, cfg: ControlData) -> tuple[list[int | None], int]:
    """n discs at a random subset of the places, numbered 1..n left to right (the overlay's
    order: ids by angle), the green one uniform among them."""
    lo, hi = max(cfg.min_discs or 2, 1), min(cfg.max_discs or cfg.positions, cfg.positions)
    n = int(rng.integers(min(lo, hi), hi + 1))
    places = sorted(int(p) for p in rng.choice(cfg.positions, n, replace=False))
    ids_at: list[int | None] = [None] * cfg.positions
    for rank, p in enumerate(places, start=1):
        ids_at[p] = rank
    return ids_at, int(rng.integers(1, n + 1))


def _sample(i: int, seed: int, rng: np.random.Generator, cfg: ControlData, ids_at: list[int | None], green: int):
    from compassnav.data import GENERATOR_VERSION
    from compassnav.data.schema import CandidateRecord, Provenance, RFTSample

    ids = list(range(1, cfg.positions + 1))
    image = control_image(rng, cfg, ids_at, green)
    # id 0 (turn around) is a candidate that is never drawn nor right, as in a view without it
    cands = [CandidateRecord(0, 0.0, math.pi, (0.0, 0.0), False, FAR_M)]
    for k in ids:
        cands.append(CandidateRecord(k, 1.0, 0.0, (float(k), 0.0), False, NEAR_M if k == green else FAR_M))
    return RFTSample(
        sample_id=f"control{seed}-{i:05d}/0/000", episode_id=f"control{seed}-{i:05d}", scene_id="control/0",
        step=0, task="objectnav", goal="green disc", image=_png(image), candidates=cands, optimal_id=green,
        certainty=1.0, system_prompt=cfg.system_prompt, user_prompt=cfg.user_prompt, prompt_version="control/1",
        provenance=Provenance("0", None, None, GENERATOR_VERSION, seed, i),
    )


def write_control_set(out: Path, samples: int, seed: int, cfg: ControlData | None = None) -> Path:
    """``samples`` control decision points as a complete Compass-Data-RFT directory."""
    from compassnav.data.writer import DatasetWriter, UnitResult, UnitStats

    cfg = cfg or ControlData()
    out = Path(out)
    writer = DatasetWriter(out, num_units=samples, seed=seed, config={"control": cfg.model_dump(mode="json")},
                           units_per_shard=max(1, min(samples, 256)))
    for i in range(samples):
        s = control_sample(i, seed, cfg)
        writer.add(UnitResult(i, [s], UnitStats(unit=i, episode_id=s.episode_id, samples=1, trajectories=1)))
    writer.close()
    return out
