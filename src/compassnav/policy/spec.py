"""Policy and Stop Agent specs as the CLI writes them, and the objects they name.

Navigation: ``oracle`` | ``random`` | ``forward`` | ``openai:URL[#MODEL]`` | ``local:DIR``.
Stop Agent: ``oracle`` | ``never`` | ``openai:URL[#MODEL]`` | ``local:DIR``.
An unknown spec is a one-line :class:`ValueError` naming the choices.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from pydantic import AfterValidator

from compassnav.policy.base import Policy
from compassnav.policy.stop import StopAgent

POLICY_KINDS = ("oracle", "random", "forward", "first", "longest", "openai", "local")
STOP_KINDS = ("oracle", "never", "openai", "local")
MODEL_KINDS = ("openai", "local")


@dataclass(frozen=True)
class Spec:
    kind: str
    target: str = ""  # URL or directory
    model: str | None = None  # openai: the model name after '#'

    def __str__(self) -> str:
        if not self.target:
            return self.kind
        return f"{self.kind}:{self.target}" + (f"#{self.model}" if self.model else "")


def parse_spec(text: str, kinds: tuple[str, ...] = POLICY_KINDS) -> Spec:
    kind, sep, rest = text.strip().partition(":")
    if kind not in kinds:
        raise ValueError(f"unknown spec {text!r}; expected one of {', '.join(k + (':...' if k in MODEL_KINDS else '') for k in kinds)}")
    if kind in MODEL_KINDS:
        if not rest:
            raise ValueError(f"spec {text!r} needs a target: {kind}:{'URL[#MODEL]' if kind == 'openai' else 'DIR'}")
        if kind == "openai":
            url, _, model = rest.partition("#")
            if not url.startswith(("http://", "https://")):
                raise ValueError(f"spec {text!r}: the URL must start with http:// or https://")
            return Spec(kind, url, model or None)
        return Spec(kind, rest)
    if sep:
        raise ValueError(f"spec {text!r}: {kind} takes no argument")
    return Spec(kind)


PolicySpec = Annotated[str, AfterValidator(lambda v: str(parse_spec(v, POLICY_KINDS)))]
"""A config field holding a navigation policy spec (checked and normalised)."""

StopSpec = Annotated[str, AfterValidator(lambda v: str(parse_spec(v, STOP_KINDS)))]
"""A config field holding a Stop Agent spec (checked and normalised)."""


def make_generator(spec: Spec, openai_cfg, local_cfg, cache_path: Path):
    """The model behind a model spec (openai: or local:), to share between policies."""
    if spec.kind == "openai":
        from compassnav.policy.openai import OpenAIGenerator  # noqa: PLC0415

        update = {"url": spec.target, **({"model": spec.model} if spec.model else {})}
        return OpenAIGenerator(openai_cfg.model_copy(update=update), cache_path, name=str(spec))
    from compassnav.policy.local import LocalConfig, LocalGenerator  # noqa: PLC0415

    base = local_cfg if local_cfg is not None else LocalConfig(path=spec.target)
    return LocalGenerator(base.model_copy(update={"path": spec.target}))


def make_policy(spec: Spec, *, seed: int, openai_cfg, local_cfg, cache_path: Path) -> Policy:
    from compassnav.policy.baselines import (  # noqa: PLC0415
        FirstPolicy,
        ForwardPolicy,
        LongestPolicy,
        OraclePolicy,
        RandomPolicy,
    )
    from compassnav.policy.model import ModelPolicy  # noqa: PLC0415

    if spec.kind == "oracle":
        return OraclePolicy()
    if spec.kind == "random":
        return RandomPolicy(seed)
    if spec.kind == "forward":
        return ForwardPolicy()
    if spec.kind == "first":
        return FirstPolicy()
    if spec.kind == "longest":
        return LongestPolicy()
    return ModelPolicy(make_generator(spec, openai_cfg, local_cfg, cache_path))


def make_stop(spec: Spec, *, openai_cfg, local_cfg, cache_path: Path, min_goal_pixels: int) -> StopAgent:
    from compassnav.policy.stop import ModelStop, NeverStop, OracleStop  # noqa: PLC0415

    if spec.kind == "oracle":
        return OracleStop(min_goal_pixels)
    if spec.kind == "never":
        return NeverStop()
    return ModelStop(make_generator(spec, openai_cfg, local_cfg, cache_path))
