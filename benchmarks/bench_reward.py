"""Gap-aware rewards per second: batched (numpy) versus scalar (pure Python), one process.

Target (issue 4): at least 1 million gap-aware rewards per second batched.
Run: ``.venv/bin/python benchmarks/bench_reward.py [--rows 200000] [--candidates 8]``.
Prints one JSON line with both rates and their ratio.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from compassnav.reward import batch_gap_aware, gap_aware_reward

TARGET_PER_S = 1_000_000
INFEASIBLE_FRACTION = 0.1
SCALAR_ROWS = 20_000
REPEATS = 5


def make_batch(rows: int, width: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Distances like Compass-Data's (0-12 m, some unreachable) and random choices."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.0, 12.0, size=(rows, width))
    d[rng.random((rows, width)) < INFEASIBLE_FRACTION] = np.nan
    return d, rng.integers(0, width, size=rows)


def best_rate(fn, n: int) -> float:
    """Items per second of the fastest of REPEATS runs (least disturbed by other load)."""
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return n / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=200_000)
    parser.add_argument("--candidates", type=int, default=8)
    args = parser.parse_args()
    d, c = make_batch(args.rows, args.candidates, seed=0)
    batched = best_rate(lambda: batch_gap_aware(d, c), args.rows)
    rows = [list(r) for r in d[:SCALAR_ROWS]]
    picks = [int(k) for k in c[:SCALAR_ROWS]]
    scalar = best_rate(lambda: [gap_aware_reward(r, k) for r, k in zip(rows, picks, strict=True)],
                       len(rows))
    result = {
        "candidates": args.candidates,
        "batched_rows": args.rows,
        "batched_per_s": round(batched),
        "scalar_per_s": round(scalar),
        "ratio": round(batched / scalar, 1),
        "target_per_s": TARGET_PER_S,
        "meets_target": batched >= TARGET_PER_S,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
