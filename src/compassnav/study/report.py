"""The study's report: ``report/study.md`` (the tables in the paper's layouts), the same as
``report/index.html``, and ``report/curves.png`` (SFT loss, GRPO reward and held-out top-1
against step). Written from ``results/`` alone, so a study with results from several
machines, or one still running, reports what it has (missing rows read ``pending``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from compassnav.study.config import StudyConfig
from compassnav.study.plan import build_plan
from compassnav.study.store import StudyDir
from compassnav.study.tables import StudyTables, label

CURVES = "curves.png"
MARKDOWN, HTML = "study.md", "index.html"
STYLE = ("body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse;margin:1em 0}"
         "td,th{border:1px solid #ccc;padding:4px 8px;text-align:left}th{background:#f3f3f3}")


def write_report(out: Path, cfg: StudyConfig | None = None) -> Path:
    """Write the report of the study in ``out``; returns ``report/study.md``."""
    sd = StudyDir(out)
    cfg = cfg or sd.saved_config()
    if cfg is None:
        raise ValueError(f"{out} holds no study (no study.json)")
    results, failures = sd.results(), sd.failures()
    tables = StudyTables(cfg, results, failures).all()
    report = sd.report_dir()
    report.mkdir(parents=True, exist_ok=True)
    plan = build_plan(cfg)
    done = sum(j.name in results for j in plan)
    wall = sum(r.get("wall_s", 0.0) for r in results.values())
    status = (f"{done} of {len(plan)} jobs have results ({len(failures)} failed); job time {wall / 60:.1f} min "
              f"in all; seeds {cfg.seeds}; model preset {cfg.model.preset}")
    curves = _plot_curves(cfg, results, report / CURVES)
    md = ["# Learning study", "", status, ""] + [t.markdown() for t in tables]
    if curves is not None:
        md += [f"![learning curves]({CURVES})", ""]
    path = report / MARKDOWN
    path.write_text("\n".join(md), encoding="utf-8")
    body = "".join(t.html() for t in tables)
    img = f'<img src="{CURVES}" alt="learning curves" width="100%">' if curves is not None else ""
    (report / HTML).write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>compassnav study</title>"
                               f"<style>{STYLE}</style></head><body><h1>Learning study</h1><p>{status}</p>{body}{img}"
                               "</body></html>", encoding="utf-8")
    return path


def _plot_curves(cfg: StudyConfig, results: dict[str, dict[str, Any]], path: Path) -> Path | None:
    train = [(j, results[j.name]) for j in build_plan(cfg) if j.kind == "train" and j.name in results]
    if not train:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    panels = ((axes[0], "loss", "SFT loss", "sft"), (axes[1], "reward", "GRPO mean reward", "rft"))
    colors: dict[str, Any] = {}
    for ax, key, title, stage in panels:
        for job, r in train:
            if r["stage"] != stage or not r[key]:
                continue
            color = colors.setdefault(job.row or "", f"C{len(colors) % 10}")
            steps, values = zip(*r[key], strict=True)
            ax.plot(steps, values, color=color, alpha=0.8, label=f"{label(job.row or '')} s{job.seed}")
        ax.set_title(title)
        ax.set_xlabel("step")
        ax.legend(fontsize=6)
    for job, r in train:
        color = colors.setdefault(job.row or "", f"C{len(colors) % 10}")
        steps, values = zip(*r["heldout_top1"], strict=True)
        axes[2].plot(steps, values, marker="o", color=color, alpha=0.8, label=f"{label(job.row or '')} s{job.seed}")
    axes[2].set_title("held-out top-1 (checkpoints)")
    axes[2].set_xlabel("step")
    axes[2].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
