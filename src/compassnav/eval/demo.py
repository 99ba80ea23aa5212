"""The evaluation part of ``make demo``: the oracle, random and forward policies (oracle Stop
Agent) on a few val episodes, each with its report, and a comparison table.

Small frames keep it under a minute on two cores; rerunning resumes the finished runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from compassnav.config import load_config
from compassnav.eval.config import EvalConfig
from compassnav.eval.report import write_report
from compassnav.eval.results import pct
from compassnav.eval.run import run_eval

DEMO_POLICIES = ("oracle", "random", "forward")
DEMO_EPISODES = 4
DEMO_CAMERA = ["sim.camera.width=320", "sim.camera.height=240"]
COMPARISON_FILE = "comparison.md"
DEMO_SPLIT = "val"


def run_eval_demo(out: Path, episodes: int = DEMO_EPISODES, workers: int = 1, progress: bool = False,
                  overrides: Sequence[str] = ()) -> dict[str, Any]:
    """Evaluate each demo policy into ``out/<policy>/`` and write its report; returns
    ``{policy: overall results}`` and writes ``out/comparison.md``. ``overrides``: more
    ``EvalConfig`` settings (the demo's furniture), after the demo's camera."""
    out = Path(out)
    summary: dict[str, Any] = {}
    for policy in DEMO_POLICIES:
        cfg = load_config(EvalConfig, None, [*DEMO_CAMERA, *overrides, f"policy={policy}", "stop=oracle", f"split={DEMO_SPLIT}"])
        run = out / policy
        results = run_eval(cfg, episodes, run, workers=workers, resume=run.exists(), progress=progress)
        summary[policy] = {**results["overall"], "report": str(write_report(run))}
    n = next(iter(summary.values()))["episodes"] if summary else 0
    lines = [f"Scored: {n} episode{'s' if n != 1 else ''} of the {DEMO_SPLIT} split (houses no Compass-Data "
             "training set of the demo uses).", "",
             "| Policy (oracle stop) | SR (%) | SPL (%) | Soft SPL (%) | Episodes |", "|---|---|---|---|---|"]
    lines += [f"| {p} | {pct(s['sr'])} | {pct(s['spl'])} | {pct(s['soft_spl'])} | {s['episodes']} |"
              for p, s in summary.items()]
    (out / COMPARISON_FILE).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return summary
