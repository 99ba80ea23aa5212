"""A fixed toy Compass-Data-RFT set for tests and benchmarks (no simulator needed).

Real prompts (``compassnav.prompts``), small seeded PNG observations, and distance
vectors in which candidate ``best`` is always the nearest with a varying gap, so a short
GRPO run has a signal a tiny model can pick up. Written with the real
:class:`~compassnav.data.writer.DatasetWriter`, so it reads like any generated set.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from compassnav.data import GENERATOR_VERSION
from compassnav.data.schema import CandidateRecord, Provenance, RFTSample
from compassnav.data.writer import DatasetWriter, UnitResult, UnitStats
from compassnav.prompts import render_prompt


def _png(rng: np.random.Generator, size: tuple[int, int]) -> bytes:
    from PIL import Image

    rgb = rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


SHORT_SYSTEM = "You are a robot. Choose one action."
SHORT_USER = "Go to the CHAIR. Actions 0-{last}. Reply <answer>k</answer>."


def toy_sample(i: int, seed: int = 0, n: int = 4, best: int | None = 1, size: tuple[int, int] = (56, 56),
               with_distances: bool = True, short_prompt: bool = True, scene_id: str = "toy/0") -> RFTSample:
    """Decision point ``i`` in scene ``scene_id``; ``best`` None cycles the nearest candidate
    through 1..n-1."""
    best = 1 + i % (n - 1) if best is None else best
    rng = np.random.default_rng(seed * 100_003 + i)
    dist: list[float | None] = [float(x) for x in rng.uniform(3.0, 8.0, n)]
    dist[best] = float(rng.uniform(0.5, 2.9))
    if not with_distances:
        dist = [None] * n
    cands = [
        CandidateRecord(k, 0.0 if k == 0 else 1.0, 3.14159 if k == 0 else 0.3 * k, (float(k), 1.0), False, dist[k])
        for k in range(n)
    ]
    prompt = render_prompt("objectnav", "chair", n)
    system, user = prompt.system, prompt.user
    if short_prompt:  # 20 tokens instead of 300: tests and benchmarks run faster
        system, user = SHORT_SYSTEM, SHORT_USER.format(last=n - 1)
    return RFTSample(
        sample_id=f"toy{i:04d}/0/000", episode_id=f"toy{i:04d}", scene_id=scene_id, step=0,
        task="objectnav", goal="chair", image=_png(rng, size), candidates=cands,
        optimal_id=best, certainty=0.5, system_prompt=system, user_prompt=user,
        prompt_version=prompt.version, provenance=Provenance("0", None, None, GENERATOR_VERSION, seed, i),
    )


def write_toy_rft_set(out: Path, samples: int = 8, seed: int = 0, *, with_distances: bool = True,
                      best: int | None = 1, size: tuple[int, int] = (56, 56), short_prompt: bool = True,
                      scene_id: str = "toy/0") -> Path:
    """``samples`` decision points, one per unit, as a complete Compass-Data-RFT directory
    (one scene, ``scene_id``: a set with another is held-out from this one)."""
    out = Path(out)
    writer = DatasetWriter(out, num_units=samples, seed=seed, config={"toy": True, "best": best},
                           units_per_shard=max(1, samples))
    for i in range(samples):
        s = toy_sample(i, seed, best=best, size=size, with_distances=with_distances, short_prompt=short_prompt,
                       scene_id=scene_id)
        writer.add(UnitResult(i, [s], UnitStats(unit=i, episode_id=s.episode_id, samples=1, trajectories=1)))
    writer.close()
    return out
