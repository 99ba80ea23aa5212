"""`compassnav eval`: run a policy over episodes, score decisions offline, write the report."""

from __future__ import annotations

from pathlib import Path

import typer

from compassnav.cli.common import (
    RESUME_HINT,
    ConfigOption,
    OverrideOption,
    command_config,
    fail,
    user_errors,
)

app = typer.Typer(no_args_is_help=True, add_completion=False)


def _config(ctx: typer.Context, config: Path | None, overrides: list[str], options: dict[str, tuple[str, object]]):
    """The EvalConfig with the README's precedence (typed options only override the file)."""
    from compassnav.eval.config import EvalConfig

    return command_config(ctx, EvalConfig, config, overrides, options)


@app.command("run")
@user_errors(resume_hint=RESUME_HINT)
def run(
    ctx: typer.Context,
    task: str = typer.Option("objectnav", help="objectnav or iin"),
    split: str = typer.Option("val", help="scene split: train, val or test"),
    episodes: int = typer.Option(20, min=1, help="episodes to evaluate"),
    policy: str = typer.Option("oracle", help="oracle | random | forward | first | longest | openai:URL[#MODEL] | local:DIR"),
    stop: str = typer.Option("oracle", help="Stop Agent: oracle | never | openai:URL[#MODEL] | local:DIR"),
    out: Path = typer.Option(..., "--out", help="run directory (episodes.jsonl, results.json, per-episode logs)"),  # noqa: B008
    workers: int = typer.Option(1, min=1, help="worker processes (or Ray CPUs with --ray-address local)"),
    ray_address: str | None = typer.Option(None, "--ray-address", help="run episodes as Ray tasks ('local' or a cluster)"),
    resume: bool = typer.Option(False, "--resume", help="continue a killed run in --out"),
    seed: int = typer.Option(0, min=0, help="episode sampling and random-policy seed"),
    lenient: bool = typer.Option(False, "--lenient", help="also score episodes ended by the budget (authors' code)"),
    scoring: str = typer.Option("paper", "--scoring", help="paper: min(geodesic, Euclidean) success distance, STOP "
                                "free (the paper's); habitat: geodesic only, STOP counted as a step (habitat-lab's)"),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress bar with ETA"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Evaluate a policy and a Stop Agent on ObjectNav / IIN episodes: SR, SPL, soft SPL,
    outcomes; writes RUN_DIR/results.json, results.md and episodes.jsonl."""
    from compassnav.data.lock import DirectoryLocked
    from compassnav.eval.run import RESULTS_FILE, TABLE_FILE, WorkerDied, run_eval

    cfg = _config(ctx, config, override, {
        "task": ("task", task), "split": ("split", split), "policy": ("policy", policy), "stop": ("stop", stop),
        "seed": ("seed", seed), "lenient": ("rules.lenient", lenient),
        "scoring": ("scoring", scoring)})
    try:
        results = run_eval(cfg, episodes, out, workers=workers, ray_address=ray_address, resume=resume,
                           progress=progress)
    except WorkerDied as exc:  # as `data generate`: one line, exit 1, what was written is kept
        fail(str(exc), code=1)
    except DirectoryLocked as exc:
        fail(str(exc))
    o = results["overall"]
    typer.echo((out / TABLE_FILE).read_text(encoding="utf-8"))
    typer.echo(f"SR {o['sr']:.3f}  SPL {o['spl']:.3f}  soft SPL {o['soft_spl']:.3f}  over {o['episodes']} episodes "
               f"({cfg.scoring} scoring) -> {out / RESULTS_FILE}")


@app.command("decisions")
@user_errors
def decisions(
    ctx: typer.Context,
    dataset: Path = typer.Argument(..., help="a Compass-Data RFT dataset directory (compassnav data generate)"),  # noqa: B008
    policy: str = typer.Option("oracle", help="oracle | random | forward | first | longest | openai:URL[#MODEL] | local:DIR"),
    out: Path = typer.Option(..., "--out", help="folder for decisions.json and decisions.jsonl"),  # noqa: B008
    limit: int | None = typer.Option(None, min=1, help="score only the first N samples"),
    seed: int = typer.Option(0, min=0, help="random-policy seed"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Offline decision evaluation: top-1 agreement with the oracle, mean gap-aware reward,
    mean regret (metres), invalid rate; overall, by category and by certainty bucket."""
    from compassnav.eval.decisions import evaluate_decisions

    cfg = _config(ctx, config, override, {"policy": ("policy", policy), "seed": ("seed", seed)})
    summary = evaluate_decisions(dataset, cfg, out, limit=limit)
    o = summary["overall"]
    typer.echo(f"{o['samples']} samples: top-1 {o['top1']:.3f}  reward {o['reward']:.3f}  regret {o['regret_m']:.3f} m  "
               f"invalid {o['invalid_rate']:.3f} -> {out / 'decisions.json'}")


@app.command("report")
@user_errors
def report(
    run_dir: Path = typer.Argument(..., help="a run directory of `compassnav eval run`"),  # noqa: B008
    max_episodes: int = typer.Option(48, "--max-episodes", min=1, help="episodes on the page (the first ones)"),
) -> None:
    """Write RUN_DIR/report/index.html: tables, per-category bars, outcomes, gallery (filter by
    outcome, sort), step viewer (every candidate with its ground-truth distance)."""
    from compassnav.eval.report import write_report

    typer.echo(f"wrote {write_report(run_dir, max_episodes)}")


@app.command("table")
@user_errors
def table(run_dirs: list[Path] = typer.Argument(..., help="run directories of `compassnav eval run`")) -> None:  # noqa: B008
    """Print several runs (methods x ObjectNav / IIN) as one markdown table in the paper's layout."""
    import json

    from compassnav.eval.results import paper_table
    from compassnav.eval.run import RESULTS_FILE

    runs = []
    for d in run_dirs:
        if not (d / RESULTS_FILE).is_file():
            fail(f"{d} has no {RESULTS_FILE}")
        runs.append(json.loads((d / RESULTS_FILE).read_text(encoding="utf-8")))
    typer.echo(paper_table(runs), nl=False)
