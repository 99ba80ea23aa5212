"""``compassnav train``: tiny model, SFT, RFT (GRPO), evaluation, plots, cluster configs.

Every command validates its config (``--config FILE``, ``--set key=value``) and its
inputs before importing torch; the training stack is imported lazily.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from compassnav.cli.common import RESUME_HINT, ConfigOption, OverrideOption, fail, user_errors

app = typer.Typer(no_args_is_help=True, add_completion=False)

DataOption = typer.Option(..., "--data", help="Compass-Data directory (RFT or SFT set)")
ModelOption = typer.Option(..., "--model", help="local Qwen2.5-VL checkpoint directory")
OutOption = typer.Option(..., "--out", help="run directory (checkpoints, metrics.jsonl, merged/)")
ResumeOption = typer.Option(False, "--resume", help="continue the run in --out from its last checkpoint")


def _config(model, path: Path | None, overrides: list[str]):
    from compassnav.config import ConfigError, load_config

    try:
        return load_config(model, path, overrides)
    except ConfigError as exc:
        fail(str(exc))


def _trained(run) -> None:
    """Print a run's summary; a run that diverged or trained nothing is one line, exit 1; an
    ``--out`` another run holds is one line, exit 2."""
    from compassnav.data.lock import DirectoryLocked
    from compassnav.train.guards import TrainingDiverged
    from compassnav.train.runs import NoTrainingStepsError

    try:
        _print(run())
    except (TrainingDiverged, NoTrainingStepsError) as exc:
        fail(str(exc), code=1)
    except DirectoryLocked as exc:
        fail(str(exc))


def _print(obj) -> None:
    typer.echo(json.dumps(obj, indent=2, default=str))


@app.command("tiny-model")
@user_errors
def tiny_model(
    out: Path = typer.Option(..., "--out", help="directory for the checkpoint"),
    seed: int = typer.Option(0, "--seed"),
    preset: str = typer.Option("tiny", "--preset", help="tiny (tests, demo) | small (learns on a CPU) | mid (50 image tokens; learns the control)"),
) -> None:
    """Build an offline Qwen2.5-VL from a config (model + locally trained tokenizer + processor)."""
    from compassnav.train.presets import PRESETS
    from compassnav.train.tiny import build_tiny_model

    if preset not in PRESETS:
        fail(f"unknown --preset {preset!r}; expected one of {', '.join(PRESETS)}")
    typer.echo(str(build_tiny_model(out, seed, preset)))


@app.command("control")
@user_errors
def control(model: Path = ModelOption, out: Path = OutOption, config: Path | None = ConfigOption,
            override: list[str] = OverrideOption) -> None:
    """Control task whose answer only the image holds: overfit one batch, then held-out accuracy."""
    from dataclasses import asdict

    from compassnav.train.control_run import ControlConfig, run_control

    cfg = _config(ControlConfig, config, override)
    _trained(lambda: asdict(run_control(cfg, model, out)))


@app.command("sft")
@user_errors(resume_hint=RESUME_HINT)
def sft(data: Path = DataOption, model: Path = ModelOption, out: Path = OutOption, resume: bool = ResumeOption,
        config: Path | None = ConfigOption, override: list[str] = OverrideOption) -> None:
    """Stage 1: SFT with LoRA (paper defaults); --set target=action-only trains from an RFT set."""
    from compassnav.train.config import SFTConfig
    from compassnav.train.sft import run_sft

    cfg = _config(SFTConfig, config, override)
    _trained(lambda: run_sft(cfg, data, model, out, resume=resume))


@app.command("rft")
@user_errors(resume_hint=RESUME_HINT)
def rft(data: Path = DataOption, model: Path = ModelOption, out: Path = OutOption, resume: bool = ResumeOption,
        config: Path | None = ConfigOption, override: list[str] = OverrideOption) -> None:
    """Stage 2: GRPO with the gap-aware hybrid reward; --model is the merged SFT checkpoint."""
    from compassnav.train.config import RFTConfig
    from compassnav.train.rft import run_rft

    cfg = _config(RFTConfig, config, override)
    _trained(lambda: run_rft(cfg, data, model, out, resume=resume))


@app.command("evaluate")
@user_errors
def evaluate(
    data: Path = DataOption,
    model: list[Path] = typer.Option(..., "--model", help="checkpoint directory (repeatable)"),
    max_samples: int | None = typer.Option(None, "--max-samples", min=1),
    max_new_tokens: int = typer.Option(32, "--max-new-tokens", min=1),
    masked: bool = typer.Option(False, "--masked", help="constrain answers to valid candidate ids"),
) -> None:
    """Offline decision evaluation on --data: top-1 agreement with the oracle, mean reward,
    invalid rate. The output names the scored set (split, scenes) and warns, on stderr and in
    ``scored.warnings``, when a model was trained on some of its scenes: score held-out data
    (a set generated from val scenes) to measure navigation, not memory."""
    from compassnav.models.generation import GenerationConfig
    from compassnav.train.evaluate import evaluate_models, scored_set

    names = {f"{p.parent.name}/{p.name}" if p.name == "merged" else p.name: p for p in model}
    scored = scored_set(names, data, max_samples)
    typer.echo(f"scoring {scored.describe()}", err=True)
    for line in scored.warnings():
        typer.secho(f"warning: {line}", fg=typer.colors.YELLOW, err=True)
    results = evaluate_models(names, data, max_samples=max_samples,
                              generation=GenerationConfig(max_new_tokens=max_new_tokens, masked=masked))
    _print({"scored": scored.to_json(), "models": results})


@app.command("plot")
@user_errors
def plot(
    runs: list[Path] = typer.Argument(..., help="run directories (each with metrics.jsonl)"),
    out: Path = typer.Option(Path("reward_curves.png"), "--out"),
    key: str = typer.Option("reward", "--key", help="metric to plot (reward, loss, kl, ...)"),
    smooth: int = typer.Option(1, "--smooth", min=1, help="moving-average window"),
) -> None:
    """Reward curves of several runs on one figure (paper Figure 6, right)."""
    from compassnav.train.plot import plot_runs

    typer.echo(str(plot_runs(runs, out, key, smooth)))


@app.command("export-config")
@user_errors
def export_config(
    stack: str = typer.Option(..., "--stack", help="easyr1 | llamafactory"),
    data: Path = DataOption,
    out: Path = typer.Option(..., "--out", help="export directory: the configs' paths are relative to it"),
    val_data: Path | None = typer.Option(
        None, "--val-data", help="EasyR1: the held-out Compass-Data set for val_files (other scenes than --data)"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Write a ready EasyR1 (RFT) or LLaMA-Factory (SFT) config with its data export (EasyR1:
    and the held-out --val-data export), plus an accelerate / DeepSpeed ZeRO-2 config for TRL
    on one node. No path in them is absolute: launch from inside --out (its README.txt)."""
    from compassnav.train.config import ExportSettings
    from compassnav.train.export import export_config as write

    _print(write(stack, data, out, _config(ExportSettings, config, override), val_data=val_data))
