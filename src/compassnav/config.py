"""Typed configuration shared by every layer.

Each layer owns one pydantic model whose defaults are the paper's values. All models
derive from :class:`StrictModel`, so an unknown key is an error that names the key.
:func:`load_config` reads YAML and applies dotted command-line overrides such as
``render.width=320``.

Config files are untrusted input: YAML aliases are refused (a 1.7 KB "alias bomb"
expands to gigabytes), as are duplicate keys (which one would win is invisible), files
over :data:`MAX_CONFIG_BYTES` and non-UTF-8 files; error messages show at most
:data:`SHOWN_INPUT_CHARS` of an offending value, never a whole (expanded) document. Values
are checked strictly (``true`` or ``2.0`` is not an integer, ``inf``/``nan`` is no
setting), so a typo is an error instead of a silently converted value.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

M = TypeVar("M", bound=BaseModel)


class ConfigError(ValueError):
    """A configuration file or override could not be turned into a valid config."""


MAX_CONFIG_BYTES = 1 << 20
"""Largest config file read (real ones are a few KB)."""
SHOWN_INPUT_CHARS = 120
"""Most characters of an offending value an error message shows."""
MAX_CONFIG_DEPTH = 32
"""Deepest nesting of mappings and lists in a config file (real ones nest 3-4 levels): a
20000-deep file used to end in a RecursionError with a 1004-line traceback."""


class StrictModel(BaseModel):
    """Base for all config models: unknown keys are rejected, values are validated with
    strict types (no bool or float for an int, no string for a number) and must be
    finite (the manifest that stores them is strict JSON)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False, strict=True,
                              allow_inf_nan=False)


class _SafeNoAliasLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` without aliases and duplicate keys, nesting at most
    :data:`MAX_CONFIG_DEPTH` levels."""

    _depth = 0

    def compose_node(self, parent, index):  # noqa: ANN001, ANN201
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, "YAML aliases (*name) are not allowed in a config",
                                              event.start_mark)
        if self._depth >= MAX_CONFIG_DEPTH:
            raise yaml.composer.ComposerError(None, None, f"nested deeper than {MAX_CONFIG_DEPTH} levels",
                                              self.peek_event().start_mark)
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):  # noqa: ANN001, ANN201
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 (PyYAML) reads "2e-2" and "1e6" as strings; YAML 1.2 and every user read them as
# numbers. This resolver makes exponent forms without a dot floats too.
_SafeNoAliasLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def safe_yaml(text: str) -> Any:
    """YAML text -> Python objects, refusing aliases and duplicate keys."""
    return yaml.load(text, Loader=_SafeNoAliasLoader)  # noqa: S506  (a SafeLoader subclass)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= SHOWN_INPUT_CHARS else text[:SHOWN_INPUT_CHARS] + "..."


def _parse_scalar(text: str) -> Any:
    """Parse an override value with YAML rules (``1`` -> int, ``true`` -> bool, ...)."""
    try:
        return safe_yaml(text)
    except yaml.YAMLError:
        return text


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``a.b.c=value`` overrides to a nested dict (in place) and return it."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} is not of the form key.path=value")
        key, value = item.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise ConfigError(f"override {item!r} has an empty key")
        node = data
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"override {item!r}: {part!r} is not a section")
            node = child
        node[parts[-1]] = _parse_scalar(value)
    return data


def _merged(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """``top`` over ``base``, section by section (a preset under a config file)."""
    out = dict(base)
    for key, value in top.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def load_config(model: type[M], path: str | Path | None = None, overrides: list[str] | None = None,
                *, base: dict[str, Any] | None = None) -> M:
    """Build ``model`` from an optional ``base`` (a preset's values), an optional YAML file
    over it, then dotted overrides.

    Raises :class:`ConfigError` with the offending key and value on any problem.
    """
    data: dict[str, Any] = copy.deepcopy(base or {})
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"config file {str(p)!r} does not exist")
        if p.stat().st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"config file {str(p)!r} is larger than {MAX_CONFIG_BYTES} bytes")
        try:
            loaded = safe_yaml(p.read_bytes().decode("utf-8")) or {}
        except UnicodeDecodeError as exc:
            raise ConfigError(f"config file {str(p)!r} is not UTF-8 text (a binary file?): {exc.reason} "
                              f"at byte {exc.start}") from None
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or type(exc).__name__
            mark = getattr(exc, "problem_mark", None)
            where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
            raise ConfigError(f"config file {str(p)!r} is not valid YAML: {problem}{where}") from None
        if not isinstance(loaded, dict):
            raise ConfigError(f"config file {str(p)!r} must contain a mapping at the top level")
        data = _merged(data, loaded)
    apply_overrides(data, list(overrides or []))
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(_problem(model, err) for err in exc.errors())
        raise ConfigError(f"invalid {model.__name__}: {problems}") from exc


def _problem(model: type[BaseModel], err: Any) -> str:
    """One validation error as text; an unknown key names its whole dotted path and, when
    the key exists under another root, the spelling this model takes."""
    loc = [str(x) for x in err["loc"]]
    if err["type"] == "extra_forbidden":
        return "; ".join(_unknown_key(model, key) for key in _leaf_keys(loc, err.get("input")))
    got = f" (got {_shown(err['input'])})" if "input" in err and not isinstance(err["input"], dict) else ""
    return f"{'.'.join(loc) or '<root>'}: {err['msg']}{got}"


def _leaf_keys(loc: list[str], value: Any) -> list[str]:
    """The dotted keys a refused section held (``sim`` holding ``{camera: {width: 1}}`` ->
    ``sim.camera.width``): what the user typed, not where validation stopped."""
    if isinstance(value, dict) and value:
        return [k for name, v in value.items() for k in _leaf_keys([*loc, str(name)], v)]
    return [".".join(loc)]


def _sub_model(model: type[BaseModel], name: str) -> type[BaseModel] | None:
    """The config model of section ``name`` of ``model`` (None: a plain field or no field)."""
    field = model.model_fields.get(name)
    if field is None:
        return None
    candidates = [field.annotation, *getattr(field.annotation, "__args__", ())]
    return next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)


def _is_key(model: type[BaseModel], parts: list[str]) -> bool:
    """Whether the dotted key ``parts`` names a field (or section) of ``model``."""
    node: type[BaseModel] | None = model
    for i, part in enumerate(parts):
        if node is None or part not in node.model_fields:
            return False
        if i < len(parts) - 1:
            node = _sub_model(node, part)
    return True


def _section_paths(model: type[BaseModel], depth: int = 3) -> list[list[str]]:
    """Dotted paths of ``model``'s sections, shallowest first, down to ``depth`` levels."""
    paths: list[list[str]] = []
    frontier: list[tuple[list[str], type[BaseModel]]] = [([], model)]
    for _ in range(depth):
        frontier = [([*path, name], sub) for path, node in frontier for name in node.model_fields
                    if (sub := _sub_model(node, name)) is not None]
        paths.extend(path for path, _ in frontier)
    return paths


def root_name(model: type[BaseModel]) -> str:
    """How messages name a config root: ``SimConfig`` -> "the sim config"."""
    stem = model.__name__.removesuffix("Config") or model.__name__
    return f"the {stem.lower()} config ({model.__name__})"


def _unknown_key(model: type[BaseModel], key: str) -> str:
    """``unknown key 'sim.camera.width'`` plus, where the key exists under another root (the
    ``--set`` roots differ per command), the spelling this command takes."""
    parts = key.split(".")
    tries = [parts[i:] for i in range(1, len(parts)) if _is_key(model, parts[i:])]  # a prefix too many
    tries += [[*path, *parts] for path in _section_paths(model) if _is_key(model, [*path, *parts])]  # one missing
    hint = f": try {'.'.join(min(tries, key=len))!r}" if tries else ""
    return f"unknown key {key!r} (this command's --set keys start at {root_name(model)}{hint})"
