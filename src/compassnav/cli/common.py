"""Options and helpers shared by the CLI groups."""

from __future__ import annotations

from pathlib import Path
from typing import NoReturn

import typer

from compassnav.config import ConfigError, load_config

ConfigOption = typer.Option(None, "--config", help="YAML config file")
OverrideOption = typer.Option([], "--set", "-s", help="dotted override, e.g. camera.width=320 (repeatable)")


def fail(message: str, code: int = 2) -> NoReturn:
    """Print a one-line error and exit with ``code`` (2 = bad input), no traceback."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code=code)


def load_sim_config(path: Path | None, overrides: list[str]):
    """The simulator config from ``--config`` and ``--set`` (clear error on bad keys)."""
    from compassnav.sim.config import SimConfig

    try:
        return load_config(SimConfig, path, overrides)
    except ConfigError as exc:
        fail(str(exc))
