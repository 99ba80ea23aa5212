"""Options and helpers shared by the CLI groups."""

from __future__ import annotations

import errno
import functools
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn, TypeVar

import typer

from compassnav.config import ConfigError, load_config

ConfigOption = typer.Option(None, "--config", help="YAML config file")
OverrideOption = typer.Option([], "--set", "-s", help="dotted override of this command's config (repeatable): keys "
                              "start at its root, e.g. camera.width=320 for sim, decide and sim-robot, "
                              "sim.camera.width=320 for data and eval")


def fail(message: str, code: int = 2) -> NoReturn:
    """Print a one-line error and exit with ``code`` (2 = bad input), no traceback."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code=code)


F = TypeVar("F", bound=Callable)

USER_ERRORS = (OSError, ValueError, NotImplementedError)
"""What bad input raises below the CLI (unwritable paths, bad values, an unavailable
backend): reported as one line, exit 2. ``COMPASSNAV_DEBUG=1`` shows the traceback."""

DEBUG_ENV = "COMPASSNAV_DEBUG"


DISK_FULL = "disk full"
SIGINT_EXIT = 128 + signal.SIGINT  # 130: what a shell reports for Ctrl-C
SIGTERM_EXIT = 128 + signal.SIGTERM  # 143


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so ``finally`` blocks run (workers are
    terminated, locks released) before the process exits with :data:`SIGTERM_EXIT`.
    A ``BaseException``, like ``KeyboardInterrupt``: no ``except Exception`` swallows it."""


_SIGNALLED: list[int] = []  # the SIGTERMs the running command received


def _raise_terminated(signum, frame) -> None:  # noqa: ANN001
    _SIGNALLED.append(signum)
    raise Terminated(signum)


def _call(command: Callable, args: tuple, kwargs: dict):
    """``command(*args, **kwargs)``; after a SIGTERM, whatever it raises is :class:`Terminated`:
    a library the signal interrupted may turn it into an error of its own (numba, landing
    mid-compile, a RuntimeError), and the run was still terminated."""
    try:
        return command(*args, **kwargs)
    except Terminated:
        raise
    except BaseException as exc:
        if _SIGNALLED:
            raise Terminated(_SIGNALLED[-1]) from exc
        raise


def _quiet_teardown(unraisable) -> None:  # noqa: ANN001
    """After a SIGTERM, what the interrupted library left half built (numba compiling a
    kernel: llvmlite objects) is finalised without its noise on stderr."""


RESUME_HINT = "rerun with --resume to continue"
"""What an interrupted run that can resume is told (data generate / distill, eval run, train)."""


def describe_os_error(exc: OSError, resume_hint: str | None = None) -> str:
    """One line for an OSError; a full disk says so plainly."""
    if exc.errno == errno.ENOSPC:
        if exc.strerror and exc.strerror.startswith(DISK_FULL):  # the writer's own message
            return exc.strerror
        where = f" writing {exc.filename!r}" if exc.filename else ""
        return f"{DISK_FULL}{where}: free space and " + (resume_hint or "rerun")
    return f"{type(exc).__name__}: {exc}"


def user_errors(command: F | None = None, *, resume_hint: str | None = None):
    """Decorate a command so bad input ends in a one-line error instead of a traceback;
    Ctrl-C and SIGTERM end in one line too, with the shell's usual exit codes. A command
    whose runs resume passes ``resume_hint`` (:data:`RESUME_HINT`), which those lines add;
    the others (serve, relay, decide, ...) say nothing of resuming."""
    if command is None:
        return functools.partial(user_errors, resume_hint=resume_hint)
    kept = f"; what was completed is kept: {resume_hint}" if resume_hint else ""

    @functools.wraps(command)
    def run(*args, **kwargs):
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
        _SIGNALLED.clear()
        try:
            return _call(command, args, kwargs)
        except USER_ERRORS as exc:
            if os.environ.get(DEBUG_ENV):
                raise
            if isinstance(exc, OSError):
                fail(describe_os_error(exc, resume_hint))
            fail(f"{exc}" if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}")
        except KeyboardInterrupt:
            fail(f"interrupted (Ctrl-C){kept}", code=SIGINT_EXIT)
        except Terminated:
            sys.unraisablehook = _quiet_teardown
            fail(f"terminated (SIGTERM){kept}", code=SIGTERM_EXIT)
        finally:
            signal.signal(signal.SIGTERM, previous)

    return run  # type: ignore[return-value]


SIM_PREFIX = "sim."
"""The prefix of simulator keys in the configs that hold one (data, eval)."""


def load_sim_config(path: Path | None, overrides: list[str]):
    """The simulator config from ``--config`` and ``--set`` (clear error on bad keys).

    Keys start at the simulator config (``backend=glb``); the ``sim.`` prefix that ``data``
    and ``eval`` commands need is accepted too (``sim.backend=glb``), so one spelling works
    everywhere: the simulator config has no field named ``sim``."""
    from compassnav.sim.config import SimConfig

    overrides = [o.removeprefix(SIM_PREFIX) for o in overrides or []]
    try:
        return load_config(SimConfig, path, overrides)
    except ConfigError as exc:
        fail(str(exc))


def typed(ctx: typer.Context, name: str) -> bool:
    """Whether option ``name`` was given on the command line (not left at its default).
    Compared by name: typer may bring its own copy of click's ParameterSource enum."""
    return getattr(ctx.get_parameter_source(name), "name", None) == "COMMANDLINE"


def command_config(ctx: typer.Context, model, path: Path | None, overrides: list[str],
                   options: dict[str, tuple[str, object]]):
    """A command's config with the README's precedence: the model's defaults < the ``--config``
    file < the options typed on the command line < ``--set``. ``options`` maps an option's
    parameter name to ``(config key, value)``; an option left at its default is not applied,
    so it never overrides the file. Bad keys or values: one line, exit 2."""
    explicit = [f"{key}={value}" for name, (key, value) in options.items() if typed(ctx, name)]
    try:
        return load_config(model, path, [*explicit, *overrides])
    except ConfigError as exc:
        fail(str(exc))
