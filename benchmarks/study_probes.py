"""What the learning study's checkpoints answer, and whether their answer depends on the view.

The study's tables say how well each row scores; this script says why, from the answer
distribution itself (``compassnav.train.probes``: the softmax at the token after
``<answer>``, teacher-forced), on the study's own held-out set (val houses) and, for
comparison, on its training set:

- the share of greedy answers per id, and the mean probability of id 1 (the most frequent
  optimum, so the best answer that ignores the image);
- the image sensitivity: the largest change of the id probabilities when the view is
  replaced by a black image (a model that reads its view moves them by a large fraction of 1);
- the Stop Agent's answers on held-out stop questions (``<answer>1</answer>`` = stop,
  ``0`` = continue), split by label: a model that answers "1" everywhere stops at the first
  question it is asked.

Usage::

    python benchmarks/study_probes.py STUDY_DIR [--samples 64] [--runs sft-s0 rft-sft-s0]

Prints one table and a JSON line per checkpoint.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

DEFAULT_RUNS = ["sft-s0", "sft-s1", "sft-s2", "rft-sft-s0", "rft-sft-binary-s0", "rft-sft-minmax-s0"]


def _stop_rows(data: Path, n: int) -> tuple[list[dict], list[int]]:
    from compassnav.data.manifest import iter_stop_samples
    from compassnav.train.datasets import prompt_messages

    rows, labels = [], []
    for s in iter_stop_samples(data):
        if len(rows) >= n:
            break
        rows.append({"prompt": prompt_messages(s), "images": [s.image], "num_candidates": 2})
        labels.append(int(s.label))
    return rows, labels


def probe(run: Path, heldout: Path, train: Path, n: int) -> dict:
    import torch

    from compassnav.models.checkpoint import load_model
    from compassnav.train.datasets import rft_rows
    from compassnav.train.probes import answer_probabilities, image_sensitivity

    torch.set_num_threads(1)
    model, processor = load_model(run / "merged")
    out: dict = {"run": run.name}
    for name, data in (("heldout", heldout), ("train", train)):
        rows = [r for r in rft_rows(data, n * 2) if r["num_candidates"] <= 10][:n]
        probs = answer_probabilities(model, processor, rows)
        greedy = [int(p.argmax()) for p in probs]
        out[name] = {
            "samples": len(rows),
            "top1": sum(g == r["optimal_id"] for g, r in zip(greedy, rows, strict=True)) / len(rows),
            "greedy_ids": dict(sorted(Counter(greedy).items())),
            "mean_p_id1": float(sum(float(p[1]) for p in probs) / len(probs)),
        }
        if name == "heldout":
            sens = image_sensitivity(model, processor, rows)
            out["black_image"] = {"max_abs_change": sens.max_abs_change, "mean_abs_change": sens.mean_abs_change,
                                  "argmax_changed": sens.argmax_changed}
    stop, labels = _stop_rows(heldout, n)
    if stop:
        p_stop = [float(p[1] / (p[0] + p[1])) for p in answer_probabilities(model, processor, stop)]
        out["stop"] = {
            "samples": len(stop),
            "positives": sum(labels),
            "answers_stop_on_positives": sum(p > 0.5 for p, y in zip(p_stop, labels, strict=True) if y) / max(sum(labels), 1),
            "answers_stop_on_negatives": sum(p > 0.5 for p, y in zip(p_stop, labels, strict=True) if not y)
            / max(len(labels) - sum(labels), 1),
            "mean_p_stop": sum(p_stop) / len(p_stop),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("study", type=Path)
    ap.add_argument("--samples", type=int, default=64, help="held-out (and training) decisions per checkpoint")
    ap.add_argument("--runs", nargs="+", default=DEFAULT_RUNS, help="run names under STUDY/work/runs")
    a = ap.parse_args()
    work = a.study / "work"
    print("| run | held-out top-1 | greedy ids (held-out) | mean P(id 1) | train top-1 | black-image change "
          "(max / mean) | stop on positives / negatives |")
    print("|---|---|---|---|---|---|---|")
    results = []
    for name in a.runs:
        r = probe(work / "runs" / name, work / "data" / "heldout", work / "data" / "train", a.samples)
        results.append(r)
        h, t, b, s = r["heldout"], r["train"], r["black_image"], r.get("stop", {})
        ids = ", ".join(f"{k}: {v}" for k, v in h["greedy_ids"].items())
        stop = f"{s['answers_stop_on_positives']:.2f} / {s['answers_stop_on_negatives']:.2f}" if s else "n/a"
        print(f"| {name} | {h['top1']:.3f} | {ids} | {h['mean_p_id1']:.3f} | {t['top1']:.3f} | "
              f"{b['max_abs_change']:.4f} / {b['mean_abs_change']:.4f} | {stop} |", flush=True)
    for r in results:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
