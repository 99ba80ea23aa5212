"""`compassnav serve`: the navigation server (FastAPI + uvicorn)."""

from __future__ import annotations

import ipaddress
import os
from pathlib import Path

import typer

from compassnav.cli.common import ConfigOption, OverrideOption, command_config, fail, user_errors

LOOPBACK_NAMES = ("localhost",)
KEEP_ALIVE_S = 30
"""How long an idle keep-alive connection between two requests is kept (a robot steps every
second or so: it keeps its connection)."""
CHECKPOINT_CONFIG = "config.json"
"""What every save_pretrained checkpoint directory holds."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` binds only this machine (a non-loopback bind needs a token)."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything


def check_local_checkpoints(specs: dict[str, str]) -> None:
    """Refuse a ``local:DIR`` that is no checkpoint directory before uvicorn starts: the
    models load in the app's startup, where a failure was uvicorn's traceback."""
    from compassnav.policy.spec import POLICY_KINDS, STOP_KINDS, parse_spec

    for option, text in specs.items():
        spec = parse_spec(text, tuple(dict.fromkeys((*POLICY_KINDS, *STOP_KINDS))))
        if spec.kind == "local" and not (Path(spec.target) / CHECKPOINT_CONFIG).is_file():
            fail(f"{option} {text}: {spec.target} is not a checkpoint directory (no {CHECKPOINT_CONFIG})")


@user_errors
def serve(
    ctx: typer.Context,
    policy: str = typer.Option("forward", help="random | forward | openai:URL[#MODEL] | local:DIR "
                               "(oracle: only with --oracle-sim)"),
    stop: str = typer.Option("never", help="Stop Agent: never | openai:URL[#MODEL] | local:DIR (oracle: --oracle-sim)"),
    host: str = typer.Option("127.0.0.1", help="address to bind; anything but loopback needs a token"),
    port: int = typer.Option(8080, min=0, max=65535, help="TCP port (0: any free port, printed on start)"),
    token: str | None = typer.Option(None, help="bearer token clients must send (default: $COMPASSNAV_TOKEN)"),
    oracle_sim: bool = typer.Option(False, "--oracle-sim", help="serve the embedded simulator's episodes with the "
                                    "oracle's ground truth (tests, the simulated robot; never a real robot)"),
    log_level: str = typer.Option("info", help="uvicorn log level"),
    config: Path | None = ConfigOption,
    override: list[str] = OverrideOption,
) -> None:
    """Serve the navigation policy over HTTP: POST /v1/sessions, POST /v1/sessions/{id}/step
    (multipart rgb + 16-bit depth PNG + meta pose) -> the chosen action and its primitives."""
    from compassnav.serve.config import TOKEN_ENV, ServeConfig

    token = token if token is not None else os.environ.get(TOKEN_ENV) or None
    if not is_loopback(host) and not token:
        fail(f"refusing to bind {host} without a token: pass --token or set {TOKEN_ENV} (or bind 127.0.0.1)")
    cfg = command_config(ctx, ServeConfig, config, override, {
        "policy": ("policy", policy), "stop": ("stop", stop), "oracle_sim": ("oracle_sim", oracle_sim)})
    check_local_checkpoints({"--policy": cfg.policy, "--stop": cfg.stop})
    import uvicorn

    from compassnav.serve.app import create_app
    from compassnav.serve.protocol import timed_protocol

    app = create_app(cfg, token)
    # no limit_concurrency: it counted idle sockets too, and refused everyone in plain text once
    # anyone held enough of them open; the protocol's read timeouts close those instead
    uvicorn.run(app, host=host, port=port, log_level=log_level, access_log=False,
                timeout_keep_alive=KEEP_ALIVE_S, http=timed_protocol(cfg.limits))
