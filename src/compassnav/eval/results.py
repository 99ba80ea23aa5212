"""Aggregates: ``results.json`` and the markdown table in the paper's layout.

``overall`` and each ``per_category`` entry hold ``sr``, ``spl``, ``soft_spl`` (fractions in
[0, 1]), ``episodes`` and the mean decisions, primitive steps, steps (as the run's ``scoring``
counts them: habitat's counts STOP), invalid-answer rate and Stop Agent calls; ``outcomes`` counts the outcome labels. The table follows the paper's
Tables 1-2 (SR / SPL in percent per task, with episode counts), then one row per category.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from compassnav.eval.measures import OUTCOME_LABELS
from compassnav.rollout.measures import mean_measures

PERCENT = 100.0


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    decisions = sum(r["decisions"] for r in rows)
    means = mean_measures(rows, ("success", "spl", "soft_spl", "distance_to_goal", "path_length", "decisions",
                                 "primitive_steps", "stop_calls"))
    return {
        "episodes": len(rows),
        "sr": means["success"],
        "spl": means["spl"],
        "soft_spl": means["soft_spl"],
        "distance_to_goal": means["distance_to_goal"],
        "path_length": means["path_length"],
        "decisions": means["decisions"],
        "primitive_steps": means["primitive_steps"],
        # the step count of the run's scoring (habitat: STOP counted); rows without one: the primitive steps
        "steps": sum(float(r.get("steps", r["primitive_steps"])) for r in rows) / len(rows) if rows else 0.0,
        # per decision, not per episode: the invalid answers over all decisions of the rows
        "invalid_rate": sum(r["invalid"] for r in rows) / decisions if decisions else 0.0,
        "stop_calls": means["stop_calls"],
    }


def aggregate(rows: list[dict[str, Any]], config: dict[str, Any]) -> dict[str, Any]:
    cats = sorted({r["category"] for r in rows})
    outcomes = Counter(r["outcome"] for r in rows)
    return {
        "overall": summarize(rows),
        "per_category": {c: summarize([r for r in rows if r["category"] == c]) for c in cats},
        "outcomes": {k: int(outcomes.get(k, 0)) for k in OUTCOME_LABELS},
        "config": config,
    }


def scoring_label(cfg: dict[str, Any]) -> str:
    """How a run was scored, in words: ``paper scoring`` (``, lenient``) or ``habitat
    scoring`` (a config recorded before ``scoring`` existed was the paper's)."""
    lenient = ", lenient" if cfg.get("rules", {}).get("lenient") else ""
    return f"{cfg.get('scoring', 'paper')} scoring{lenient}"


def pct(x: float) -> str:
    return f"{PERCENT * x:.1f}"


def markdown_table(results: dict[str, Any]) -> str:
    cfg, o = results["config"], results["overall"]
    task = {"objectnav": "ObjectNav", "iin": "IIN"}.get(cfg.get("task", ""), cfg.get("task", "?"))
    lines = [
        f"Policy `{cfg.get('policy')}`, Stop Agent `{cfg.get('stop')}`, split `{cfg.get('split')}` "
        f"({scoring_label(cfg)})",
        "",
        f"| Method | {task} SR (%) | {task} SPL (%) | Soft SPL (%) | Episodes |",
        "|---|---|---|---|---|",
        f"| {_method(cfg)} | {pct(o['sr'])} | {pct(o['spl'])} | "
        f"{pct(o['soft_spl'])} | {o['episodes']} |",
        "",
        "| Category | SR (%) | SPL (%) | Soft SPL (%) | Episodes |",
        "|---|---|---|---|---|",
    ]
    for cat, s in results["per_category"].items():
        lines.append(f"| {cat} | {pct(s['sr'])} | {pct(s['spl'])} | {pct(s['soft_spl'])} | {s['episodes']} |")
    lines += ["", "| Outcome | Episodes |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in results["outcomes"].items()]
    return "\n".join(lines) + "\n"


TASK_COLUMNS = (("objectnav", "ObjectNav"), ("iin", "IIN"))


def _method(cfg: dict[str, Any]) -> str:
    """A table's method label: policy + Stop Agent, and the scoring where it is habitat-lab's
    (so a run scored both ways shows as two rows)."""
    scoring = cfg.get("scoring", "paper")
    return f"{cfg['policy']} + {cfg['stop']} stop" + ("" if scoring == "paper" else f" ({scoring} scoring)")


def paper_table(runs: list[dict[str, Any]]) -> str:
    """Several runs' results side by side as the paper's Tables 1-2: one row per method
    (policy + Stop Agent, and the scoring where it is habitat-lab's), SR / SPL (%) per task
    with episode counts; "-" where a method has no run of that task. A later run of the same
    method and task replaces an earlier one."""
    rows: dict[str, dict[str, dict[str, Any]]] = {}
    for r in runs:
        cfg = r["config"]
        rows.setdefault(_method(cfg), {})[cfg["task"]] = r["overall"]
    head = "| Method | " + " | ".join(f"{name} SR (%) | {name} SPL (%) | {name} episodes" for _, name in TASK_COLUMNS) + " |"
    lines = [head, "|---|" + "---|---|---|" * len(TASK_COLUMNS)]
    for method, tasks in rows.items():
        cells = []
        for task, _ in TASK_COLUMNS:
            o = tasks.get(task)
            cells += [pct(o["sr"]), pct(o["spl"]), str(o["episodes"])] if o else ["-", "-", "-"]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
