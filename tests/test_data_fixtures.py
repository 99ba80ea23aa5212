"""Synthetic Compass-Data samples for the data-layer tests (no simulator needed)."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from compassnav.data import GENERATOR_VERSION
from compassnav.data.schema import CandidateRecord, Provenance, RFTSample, SFTSample
from compassnav.data.writer import UnitResult, UnitStats
from compassnav.prompts import render_prompt


def png(seed: int, size: tuple[int, int] = (32, 24)) -> bytes:
    rgb = np.random.default_rng(seed).integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


def make_sample(
    unit: int,
    step: int,
    n: int = 4,
    task: str = "objectnav",
    sft: bool = False,
    branch: str = "0",
    distances: list[float | None] | None = None,
) -> RFTSample:
    """A sample with ``n`` candidates; ``distances`` (indexed by id, None = unreachable)
    overrides the seeded random ones, which leave candidate 2 unreachable."""
    if distances is not None:
        dist = list(distances)
        n = len(dist)
    else:
        rng = np.random.default_rng(unit * 1000 + step)
        dist = [float(x) for x in rng.uniform(1.0, 8.0, n)]
        if n > 2:
            dist[2] = None  # one unreachable candidate
    cands = [
        CandidateRecord(i, 0.0 if i == 0 else 1.0 + 0.1 * i, 3.14159 if i == 0 else 0.3 * i, (float(i), 2.0), i % 2 == 0, dist[i])
        for i in range(n)
    ]
    best = min((c for c in cands if c.distance is not None), key=lambda c: c.distance)
    prompt = render_prompt(task, "chair", n)
    kw = dict(
        sample_id=f"ep{unit:04d}/{branch}/{step:03d}",
        episode_id=f"ep{unit:04d}",
        scene_id="procedural/train/00001",
        step=step,
        task=task,
        goal="chair",
        image=png(unit * 100 + step),
        goal_image=png(7) if task == "iin" else None,
        candidates=cands,
        optimal_id=best.id,
        certainty=0.42,
        system_prompt=prompt.system,
        user_prompt=prompt.user,
        prompt_version=prompt.version,
        provenance=Provenance(branch, None, None, GENERATOR_VERSION, 0, unit),
        pose=(1.0, 2.0, 0.5),
    )
    if sft:
        return SFTSample(**kw, response=f"<think>go</think><answer>{best.id}</answer>", teacher_model="t")
    return RFTSample(**kw)


def make_unit(unit: int, steps: int = 3, **kw) -> UnitResult:
    samples = [make_sample(unit, s, **kw) for s in range(steps)]
    return UnitResult(unit, samples, UnitStats(unit=unit, episode_id=f"ep{unit:04d}", category="chair", success=True, spl=0.8, samples=steps, trajectories=1))
