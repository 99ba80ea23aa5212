"""``compassnav study``: the learning study (the paper's training ablations at CPU scale).

``study run`` runs every job without a result (resumable after a kill: rerun the same
command), then writes the report; ``study report`` rewrites the report from the results;
``study status`` lists the jobs and what became of them.
"""

from __future__ import annotations

from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, fail, user_errors

app = typer.Typer(no_args_is_help=True, add_completion=False)

StudyOut = typer.Option(..., "--out", help="study directory (results/, report/, work/)")
StudyArg = typer.Argument(None, help="a study directory (or --out, as for study run)")
StudyOutOption = typer.Option(None, "--out", help="the study directory, as for study run")


def _study_dir(study: Path | None, out: Path | None) -> Path:
    """STUDY or --out (the same directory ``study run --out`` wrote), exactly one of them."""
    if (study is None) == (out is None):
        fail("name the study directory once: STUDY or --out STUDY")
    return study if study is not None else out  # type: ignore[return-value]


@app.command("run")
@user_errors
def run(
    out: Path = StudyOut,
    preset: str | None = typer.Option(None, "--preset", help="quick (minutes, checks the plumbing) | full (the study); "
                                      "default: the config recorded in --out, else full"),
    workers: int = typer.Option(1, "--workers", min=1, help="processes running jobs side by side (one torch thread each)"),
    join: bool = typer.Option(False, "--join", hidden=True, help="run as an extra process of the study in --out"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Run (or resume) a study into --out and write its report (report/study.md, index.html)."""
    from compassnav.config import ConfigError
    from compassnav.study import StudyDir, StudyDirError, preset_config, run_study, write_report

    sd = StudyDir(out)
    try:
        saved = sd.saved_config()
        if preset is None and saved is not None and config is None and not override:
            cfg = saved
        elif join:
            if saved is None:
                fail(f"--join: {out} holds no study")
            cfg = saved
        else:
            cfg = preset_config(preset or "full", config, override)
        if cfg.model.checkpoint is not None:  # before any job: a wrong path fails now, not in three model jobs
            from compassnav.models.checkpoint import ModelDirError, check_model_dir

            try:
                check_model_dir(Path(cfg.model.checkpoint))
            except ModelDirError as exc:
                fail(f"model.checkpoint: {exc}")
        outcome = run_study(cfg, out, workers=workers, join=join,
                            echo=lambda line: typer.echo(line, err=True))
    except (ConfigError, StudyDirError) as exc:
        fail(str(exc))
    if join:
        return
    report = write_report(out, cfg)
    typer.echo(f"report: {report}")
    if not outcome.ok:
        for name, error in outcome.failed.items():
            typer.secho(f"failed: {name}: {error}", fg=typer.colors.RED, err=True)
        if outcome.blocked:
            typer.secho(f"not run ({len(outcome.blocked)} jobs need a failed one): {', '.join(outcome.blocked[:6])}"
                        f"{' ...' if len(outcome.blocked) > 6 else ''}", fg=typer.colors.RED, err=True)
        fail("the study has failed jobs (rerun the same command to retry them)", code=1)


@app.command("report")
@user_errors
def report(study: Path | None = StudyArg, out: Path | None = StudyOutOption) -> None:
    """Write STUDY/report/ from STUDY/results/ (rows without results read 'pending')."""
    from compassnav.study import write_report

    typer.echo(str(write_report(_study_dir(study, out))))


@app.command("status")
@user_errors
def status(study: Path | None = StudyArg, out: Path | None = StudyOutOption) -> None:
    """List the study's jobs: done (with wall time), failed (with the error) or pending."""
    from compassnav.study import StudyDir, build_plan

    study = _study_dir(study, out)
    sd = StudyDir(study)
    cfg = sd.saved_config()
    if cfg is None:
        fail(f"{study} holds no study")
    results, failures = sd.results(), sd.failures()
    plan = build_plan(cfg)
    for job in plan:
        if job.name in results:
            typer.echo(f"done     {job.name} ({results[job.name].get('wall_s', 0):.0f} s)")
        elif job.name in failures:
            typer.echo(f"failed   {job.name}: {failures[job.name].get('error', '')}")
        else:
            typer.echo(f"pending  {job.name}")
    typer.echo(f"{sum(j.name in results for j in plan)} of {len(plan)} done, {len(failures)} failed")
