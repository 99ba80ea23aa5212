"""Options and helpers shared by the CLI groups."""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn, TypeVar

import typer

from compassnav.config import ConfigError, load_config

ConfigOption = typer.Option(None, "--config", help="YAML config file")
OverrideOption = typer.Option([], "--set", "-s", help="dotted override, e.g. camera.width=320 (repeatable)")


def fail(message: str, code: int = 2) -> NoReturn:
    """Print a one-line error and exit with ``code`` (2 = bad input), no traceback."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code=code)


F = TypeVar("F", bound=Callable)

USER_ERRORS = (OSError, ValueError, NotImplementedError)
"""What bad input raises below the CLI (unwritable paths, bad values, an unavailable
backend): reported as one line, exit 2. ``COMPASSNAV_DEBUG=1`` shows the traceback."""

DEBUG_ENV = "COMPASSNAV_DEBUG"


def user_errors(command: F) -> F:
    """Decorate a command so bad input ends in a one-line error instead of a traceback."""

    @functools.wraps(command)
    def run(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except USER_ERRORS as exc:
            if os.environ.get(DEBUG_ENV):
                raise
            fail(f"{exc}" if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}")

    return run  # type: ignore[return-value]


def load_sim_config(path: Path | None, overrides: list[str]):
    """The simulator config from ``--config`` and ``--set`` (clear error on bad keys)."""
    from compassnav.sim.config import SimConfig

    try:
        return load_config(SimConfig, path, overrides)
    except ConfigError as exc:
        fail(str(exc))
