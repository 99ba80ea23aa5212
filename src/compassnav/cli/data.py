"""`compassnav data ...` commands: generate, export, stats, distill.

Heavy modules (simulator, pyarrow writers, matplotlib, httpx) are imported inside the
commands so ``compassnav --help`` stays fast. Bad input exits with status 2 and a
one-line message (:func:`~compassnav.cli.common.user_errors`, as ``sim`` and ``decide``);
a run that wrote nothing usable, or has failed units left, exits with status 1 and says
so; Ctrl-C and SIGTERM exit 130 / 143 with one line.

Precedence of settings, for every command: defaults < ``--config`` file < options given
on the command line < ``--set``. An option left at its default never overrides the file.
"""

from __future__ import annotations

from pathlib import Path

import typer

from compassnav.cli.common import RESUME_HINT, command_config, fail, user_errors

app = typer.Typer(no_args_is_help=True, add_completion=False)

ConfigOpt = typer.Option(None, "--config", help="YAML GenDataConfig file")
SetOpt = typer.Option([], "--set", "-s", help="dotted override, e.g. sim.camera.width=320 (repeatable)")


def _gen_config(ctx: typer.Context, config: Path | None, overrides: list[str], **fields):
    """The run's GenDataConfig: defaults < config file < the given ``fields`` options that
    were typed on the command line < ``--set``."""
    from compassnav.data.config import GenDataConfig  # noqa: PLC0415

    return command_config(ctx, GenDataConfig, config, overrides, {k: (k, v) for k, v in fields.items()})


def _finish(out: Path, manifest: dict) -> None:
    """Failed units or an unfinished run: a summary and exit 1 (nothing hidden as success)."""
    c = manifest["counts"]
    if c["units_failed"]:
        _warn_first_failure(manifest)
    if manifest["status"] != "complete":
        why = manifest.get("last_run", {}).get("stopped")
        left = manifest["num_units"] - manifest["completed_units"]
        fail(f"{out}: run not complete: {c['units_failed']} failed unit(s), {left} unit(s) not run"
             f"{f' (stopped: {why})' if why else ''}; rerun with --resume to retry them", code=1)


TEACHER_OPTIONS = {"url": "--teacher-url", "model": "--model", "timeout_s": "--timeout", "retries": "--retries"}
"""TeacherConfig fields set from distill's options, to name the option in errors."""


def _option_errors(exc, options: dict[str, str]) -> str:
    """A pydantic ValidationError as one line naming the command-line options."""
    return "; ".join(
        f"{options.get(str(err['loc'][0]), '.'.join(map(str, err['loc'])))}: {err['msg']} (got {err.get('input')!r})"
        for err in exc.errors()
    )


def _warn_first_failure(manifest: dict) -> None:
    first = next(s for sh in manifest["shards"] for s in sh["unit_stats"] if s["error"])
    typer.secho(f"first failed unit {first['unit']}: {first['error'].splitlines()[0]}", fg=typer.colors.YELLOW, err=True)


def _progress():
    from rich.progress import (  # noqa: PLC0415
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn(),
    )


@app.command()
@user_errors(resume_hint=RESUME_HINT)
def generate(
    ctx: typer.Context,
    out: Path = typer.Option(Path("data/rft"), "--out", help="output directory (must be empty unless --resume)"),
    task: str = typer.Option("objectnav", "--task", help="objectnav | iin"),
    split: str = typer.Option("train", "--split", help="train | val | test scenes"),
    episodes: int = typer.Option(200, "--episodes", min=1, help="episodes (work units) to generate"),
    seed: int = typer.Option(0, "--seed", min=0, help="seed of the episodes (houses depend only on the scene index): same seed, same dataset"),
    workers: int = typer.Option(1, "--workers", min=1, help="worker processes"),
    ray_address: str = typer.Option(None, "--ray-address", help="Ray cluster address ('local' = start one)"),
    resume: bool = typer.Option(False, "--resume", help="continue the run recorded in --out"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar"),
    config: Path = ConfigOpt,
    overrides: list[str] = SetOpt,
) -> None:
    """Generate Compass-Data-RFT: dense candidate distances with backtracking branches."""
    cfg = _gen_config(ctx, config, overrides, task=task, split=split)
    from compassnav.data.generate import SplitTooSmallError, check_run_arguments, generate_dataset  # noqa: PLC0415
    from compassnav.data.lock import DirectoryLocked  # noqa: PLC0415
    from compassnav.data.parallel import WorkerDied  # noqa: PLC0415
    from compassnav.data.writer import OutputDirError  # noqa: PLC0415

    check_run_arguments(seed, workers, ray_address)  # before the progress bar starts

    samples = 0
    progress = None if quiet else _progress()
    bar = None
    if progress is not None:
        progress.start()
        bar = progress.add_task("generate", total=episodes, info="")

    def on_unit(result, done: int, total: int) -> None:
        nonlocal samples
        samples += len(result.samples)
        if progress is not None and bar is not None:
            progress.update(bar, completed=done, info=f"{samples} samples")

    try:
        manifest = generate_dataset(cfg, episodes=episodes, seed=seed, out=out, workers=workers,
                                    ray_address=ray_address, resume=resume, on_unit=on_unit)
    except (OutputDirError, SplitTooSmallError, DirectoryLocked) as exc:
        fail(str(exc))
    except WorkerDied as exc:
        fail(str(exc), code=1)
    finally:
        if progress is not None:
            progress.stop()
    c = manifest["counts"]
    typer.echo(
        f"{out}: {c['samples']} samples, {c['trajectories']} trajectories from {c['units']} episodes "
        f"(oracle-rollout SR {c['rollout_sr']:.3f}, SPL {c['rollout_spl']:.3f}, {c['units_failed']} failed units); filters {manifest['filters']}"
    )
    _finish(out, manifest)
    if c["samples"] == 0:
        fail("no samples were generated", code=1)


@app.command()
@user_errors
def export(
    data_dir: Path = typer.Argument(..., help="a Compass-Data directory (manifest.json + shards)"),
    fmt: str = typer.Option(..., "--format", help="hf | llamafactory | easyr1 | verl | compassnav-public"),
    out: Path = typer.Option(..., "--out", help="export directory"),
    overwrite: bool = typer.Option(False, "--overwrite", help="replace a previous export (never a dataset or other files)"),
    no_verify: bool = typer.Option(False, "--no-verify", help="skip checking each shard's sha256 against the manifest"),
) -> None:
    """Export to a training framework's format and check it loads as that framework loads it."""
    from compassnav.data.exports import ExportError  # noqa: PLC0415
    from compassnav.data.exports import export as do_export  # noqa: PLC0415
    from compassnav.data.lock import DirectoryLocked  # noqa: PLC0415

    try:
        report = do_export(data_dir, fmt, out, overwrite=overwrite, verify=not no_verify)
    except (ExportError, FileNotFoundError, DirectoryLocked) as exc:
        fail(str(exc))
    typer.echo(f"{report.out}: {report.rows} rows as {report.format} ({', '.join(report.files[:4])}{'...' if len(report.files) > 4 else ''})")


@app.command()
@user_errors
def stats(
    data_dir: Path = typer.Argument(..., help="a Compass-Data directory"),
    out: Path = typer.Option(..., "--out", help="directory for stats.md, stats.json and PNG plots"),
    no_verify: bool = typer.Option(False, "--no-verify", help="skip checking each shard's sha256 against the manifest"),
) -> None:
    """Dataset statistics: categories (Figure 8), steps, candidates, certainty, filters."""
    from compassnav.data.stats import write_stats  # noqa: PLC0415

    try:
        st, files = write_stats(data_dir, out, verify=not no_verify)
    except FileNotFoundError as exc:
        fail(str(exc))
    if st.status != "complete":
        typer.secho(f"warning: {data_dir} is an unfinished run ({st.status}): these statistics cover only "
                    "its completed shards", fg=typer.colors.YELLOW, err=True)
    typer.echo(f"{out}: {st.samples} samples, {st.trajectories} trajectories; wrote {', '.join(files)}")


@app.command()
@user_errors(resume_hint=RESUME_HINT)
def distill(
    ctx: typer.Context,
    teacher_url: str = typer.Option(..., "--teacher-url", help="OpenAI-compatible base URL, e.g. http://host:8000/v1"),
    model: str = typer.Option(..., "--model", help="served model name, e.g. Qwen/QVQ-72B-Preview"),
    out: Path = typer.Option(Path("data/sft"), "--out", help="output directory"),
    task: str = typer.Option("objectnav", "--task", help="objectnav | iin (the teacher sees IIN's composite view)"),
    split: str = typer.Option("train", "--split", help="train | val | test scenes"),
    episodes: int = typer.Option(50, "--episodes", min=1),
    seed: int = typer.Option(0, "--seed", min=0),
    cache: Path = typer.Option(None, "--cache", help="response cache (JSONL); default OUT/../<out>.teacher-cache.jsonl"),
    resume: bool = typer.Option(False, "--resume", help="continue the run recorded in --out"),
    timeout: float = typer.Option(120.0, "--timeout", help="seconds per request"),
    retries: int = typer.Option(3, "--retries", help="retries on timeouts / 5xx"),
    quiet: bool = typer.Option(False, "--quiet"),
    config: Path = ConfigOpt,
    overrides: list[str] = SetOpt,
) -> None:
    """Compass-Data-SFT: the teacher acts as the ObjectNav (or IIN) policy; steps of its
    successful episodes become `<think>...</think><answer>k</answer>` samples."""
    cfg = _gen_config(ctx, config, overrides, task=task, split=split)
    from pydantic import ValidationError  # noqa: PLC0415

    from compassnav.data.config import TeacherConfig  # noqa: PLC0415
    from compassnav.data.distill import distill_dataset  # noqa: PLC0415
    from compassnav.data.lock import DirectoryLocked  # noqa: PLC0415
    from compassnav.data.teacher import TeacherClient  # noqa: PLC0415
    from compassnav.data.writer import OutputDirError  # noqa: PLC0415
    from compassnav.endpoint import EndpointRefused, ResponseCache  # noqa: PLC0415

    try:
        tcfg = TeacherConfig(url=teacher_url, model=model, timeout_s=timeout, retries=retries)
    except ValidationError as exc:
        fail(_option_errors(exc, TEACHER_OPTIONS))
    cache_path = cache or out.parent / f"{out.name}.teacher-cache.jsonl"
    client = TeacherClient(tcfg, ResponseCache(cache_path))  # URL, model and cache checked before any work
    progress = None if quiet else _progress()
    bar = progress.add_task("distill", total=episodes, info="") if progress else None
    if progress:
        progress.start()

    def on_unit(result, done: int, total: int) -> None:
        if progress is not None and bar is not None:
            progress.update(bar, completed=done, info=f"{result.stats.samples} samples")

    try:
        manifest = distill_dataset(cfg, tcfg, episodes=episodes, seed=seed, out=out, cache_path=cache_path,
                                   resume=resume, on_unit=on_unit, client=client)
    except (OutputDirError, DirectoryLocked) as exc:
        fail(str(exc))
    except EndpointRefused as exc:  # e.g. HTTP 401 / 404: wrong key, URL or model name
        fail(f"{exc} (check --teacher-url, --model and the API key)")
    finally:
        if progress:
            progress.stop()
    c = manifest["counts"]
    typer.echo(f"{out}: {c['samples']} SFT samples from {c['rollout_sr']:.1%} successful teacher episodes; teacher {manifest['teacher_counts']}")
    _finish(out, manifest)
