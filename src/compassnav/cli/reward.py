"""`compassnav reward ...`: score one response, or write the paper's reward analysis."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, fail, user_errors

app = typer.Typer(no_args_is_help=True, add_completion=False)

HEATMAP_CMAP = "viridis"
BAR_COLORS = {"binary": "#9e9e9e", "minmax": "#64b5f6", "gap_aware": "#e53935"}
OutDirOption = typer.Option(Path("out/reward"), help="directory for the PNGs, CSVs and summary")
REWARD_LABELS = {"binary": "Binary", "minmax": "Min-Max", "gap_aware": "Gap-aware (ours)"}


def _reward_config(config: Path | None, override: list[str]):
    from compassnav.config import ConfigError, load_config
    from compassnav.reward import RewardConfig

    try:
        return load_config(RewardConfig, config, override)
    except ConfigError as exc:
        fail(str(exc))


@app.command("score")
@user_errors
def score(
    distances: str = typer.Option(..., help='JSON: {"1": 2.1, "2": 3.4} or [3.4, 2.1]; null = unreachable'),
    response: str = typer.Option(..., help="policy response, <think>...</think><answer>k</answer>"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Print every reward of one response as JSON (the configured kind gives 'overall')."""
    from compassnav.reward import (
        DistanceFormatError,
        binary_reward,
        certainty,
        gap_aware_reward,
        minmax_reward,
        parse_answer,
        parse_distances,
        score_response,
    )
    from compassnav.reward.distances import check_metres

    cfg = _reward_config(config, override)
    try:
        vec = check_metres(parse_distances(distances, zero_is_last_key=cfg.zero_is_last_key))
    except DistanceFormatError as exc:
        fail(str(exc))
    parsed = parse_answer(response)
    result = score_response(response, vec, cfg)
    out = {
        "kind": cfg.kind,
        "choice": parsed.choice,
        "well_formed": parsed.well_formed,
        "certainty": certainty(vec, eps=cfg.eps),
        "gap_aware": gap_aware_reward(vec, parsed.choice, tau=cfg.tau, beta_max=cfg.beta_max, eps=cfg.eps),
        "binary": binary_reward(vec, parsed.choice),
        "minmax": minmax_reward(vec, parsed.choice),
        "accuracy": result.accuracy,
        "format": result.format,
        "overall": result.overall,
    }
    typer.echo(json.dumps(out, indent=2))


def _write_figure4(rows, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from compassnav.reward.analysis import FIGURE4_SCENARIOS, RANKS

    fig, axes = plt.subplots(1, len(FIGURE4_SCENARIOS), figsize=(12, 3.6), sharey=True)
    width = 0.26
    x = np.arange(len(RANKS))
    for ax, sc in zip(axes, FIGURE4_SCENARIOS, strict=True):
        mine = {r.rank: r for r in rows if r.scenario == sc.name}
        for k, kind in enumerate(BAR_COLORS):
            values = [getattr(mine[rank], kind) for rank in RANKS]
            bars = ax.bar(x + (k - 1) * width, values, width, color=BAR_COLORS[kind], label=REWARD_LABELS[kind])
            ax.bar_label(bars, fmt="%.2f", fontsize=7, padding=1)
        ax.set_xticks(x, [f"{rank}\n{mine[rank].distance:g} m" for rank in RANKS])
        ax.set_title(sc.title)
        ax.set_ylim(0, 1.15)
    axes[0].set_ylabel("reward")
    axes[0].legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(out / "figure4_reward_comparison.png", dpi=120)
    plt.close(fig)


def _write_heatmaps(maps: dict, taus, betas, cfg, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(maps), figsize=(10, 4))
    for ax, (title, grid) in zip(axes, maps.items(), strict=True):
        im = ax.imshow(grid, origin="lower", cmap=HEATMAP_CMAP, vmin=0.0, vmax=1.0, aspect="auto")
        ax.set_xticks(range(len(taus)), [f"{t:g}" for t in taus], fontsize=7)
        ax.set_yticks(range(len(betas)), [f"{b:g}" for b in betas], fontsize=7)
        ax.set_xlabel("temperature tau")
        ax.set_ylabel("max bonus beta_max")
        ax.set_title(title, fontsize=9)
        if cfg.tau in taus and cfg.beta_max in betas:
            ax.scatter([list(taus).index(cfg.tau)], [list(betas).index(cfg.beta_max)], marker="s",
                       s=120, facecolors="none", edgecolors="red", linewidths=1.5)
        fig.colorbar(im, ax=ax, label="reward(best) - reward(second)")
    fig.tight_layout()
    fig.savefig(out / "gap_heatmaps.png", dpi=120)
    plt.close(fig)


@app.command("analyze")
@user_errors
def analyze(
    out: Path = OutDirOption,
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """The paper's Figure 4 (reward comparison) and Figure 6-left (reward-gap heatmaps)."""
    import csv
    from dataclasses import asdict, fields

    from compassnav.reward.analysis import (
        DEFAULT_BETA_GRID,
        DEFAULT_TAU_GRID,
        HIGH_CERTAINTY,
        LOW_CERTAINTY,
        RankedReward,
        figure4_rows,
        gap_heatmap,
        summary_markdown,
    )
    from compassnav.reward.functions import certainty

    cfg = _reward_config(config, override)
    out.mkdir(parents=True, exist_ok=True)
    rows = figure4_rows(cfg)
    with (out / "figure4_reward_comparison.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=[f.name for f in fields(RankedReward)])
        writer.writeheader()
        writer.writerows(asdict(r) for r in rows)
    _write_figure4(rows, out)
    maps = {}
    with (out / "gap_heatmaps.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["scenario", "beta_max", "tau", "gap"])
        for sc in (HIGH_CERTAINTY, LOW_CERTAINTY):
            grid = gap_heatmap(sc, DEFAULT_TAU_GRID, DEFAULT_BETA_GRID, cfg.eps)
            g = certainty(sc.distances, eps=cfg.eps)
            maps[f"{'high' if sc is HIGH_CERTAINTY else 'low'} certainty (g = {g:.2f}): {list(sc.distances)}"] = grid
            for i, beta in enumerate(DEFAULT_BETA_GRID):
                for j, tau in enumerate(DEFAULT_TAU_GRID):
                    writer.writerow([sc.name, beta, tau, f"{grid[i, j]:.6f}"])
    _write_heatmaps(maps, DEFAULT_TAU_GRID, DEFAULT_BETA_GRID, cfg, out)
    (out / "summary.md").write_text(summary_markdown(rows, cfg))
    typer.echo(f"wrote Figure 4 and Figure 6-left reward analysis to {out}")
