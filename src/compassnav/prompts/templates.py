"""The paper's prompt templates (Appendix "PROMPTS") as versioned package data.

The texts live in ``*.txt`` files beside this module, listed in ``templates.yaml``; data
generation, distillation, training and evaluation all render them through
:func:`render_prompt`, so a sample's ``prompt_version`` says exactly which wording the
model saw. The version id is ``<yaml version>+<sha256 of all texts, 10 hex>``: editing
a text without bumping the version still changes the id.

Goals arrive as internal category ids (``potted_plant``, ``tv_monitor``); the model
reads them as words (``POTTED PLANT``, ``tv monitor``): :func:`goal_display_name`
turns an id into the text filled into ``{goal}``, the templates stay verbatim.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import yaml

NAV_TASKS = ("objectnav", "iin")
STOP_TASKS = ("stop_objectnav", "stop_iin")


@dataclass(frozen=True)
class Prompt:
    """A rendered system + user prompt pair and the template version that produced it."""

    system: str
    user: str
    version: str


@dataclass(frozen=True)
class _Template:
    system: str
    user: str
    goal_case: str


@lru_cache(maxsize=1)
def _load() -> tuple[str, dict[str, _Template]]:
    root = resources.files(__package__)
    spec = yaml.safe_load((root / "templates.yaml").read_text(encoding="utf-8"))
    digest = hashlib.sha256()
    templates: dict[str, _Template] = {}
    for name in sorted(spec["templates"]):
        entry = spec["templates"][name]
        texts = []
        for part in ("system", "user"):
            text = (root / entry[part]).read_text(encoding="utf-8").rstrip("\n")
            digest.update(f"{name}/{part}\0{text}\0".encode())
            texts.append(text)
        if entry["goal_case"] not in ("upper", "as_is"):
            raise ValueError(f"templates.yaml: {name}.goal_case must be 'upper' or 'as_is'")
        templates[name] = _Template(texts[0], texts[1], entry["goal_case"])
    return f"{spec['version']}+{digest.hexdigest()[:10]}", templates


def template_version() -> str:
    """The id recorded in every sample's ``prompt_version``."""
    return _load()[0]


def raw_template(task: str) -> tuple[str, str]:
    """The unrendered (system, user) texts of ``task`` (for tests and docs)."""
    _, templates = _load()
    if task not in templates:
        raise ValueError(f"unknown prompt task {task!r}; expected one of {sorted(templates)}")
    t = templates[task]
    return t.system, t.user


CATEGORY_ID_SEPARATOR = "_"
"""Joins the words of a multi-word category id (``potted_plant``, ``tv_monitor``)."""


def goal_display_name(goal: str) -> str:
    """The words a model reads for a category id: ``potted_plant`` -> ``potted plant``,
    ``tv_monitor`` -> ``tv monitor``; single-word ids (``chair``) are unchanged."""
    return " ".join(w for w in goal.strip().split(CATEGORY_ID_SEPARATOR) if w)


def render_prompt(task: str, goal: str, num_actions: int | None = None) -> Prompt:
    """Fill a template: ``{goal}`` (the goal's display name, :func:`goal_display_name`,
    upper-cased for ObjectNav as in ``goal.upper()``) and ``{num_arrows}`` =
    ``num_actions - 1`` (action 0, turn around, is not an arrow).

    ``task`` is ``objectnav`` / ``iin`` (navigation, needs ``num_actions`` >= 1) or
    ``stop_objectnav`` / ``stop_iin`` (the Stop Agent; ``num_actions`` is ignored).
    """
    version, templates = _load()
    if task not in templates:
        raise ValueError(f"unknown prompt task {task!r}; expected one of {sorted(templates)}")
    if not isinstance(goal, str) or not goal.strip():
        raise ValueError("goal must be a non-empty string")
    t = templates[task]
    name = goal_display_name(goal)
    if not name:
        raise ValueError(f"goal {goal!r} has no name to show")
    values = {"goal": name.upper() if t.goal_case == "upper" else name}
    if task in NAV_TASKS:
        if num_actions is None or int(num_actions) < 1:
            raise ValueError(f"num_actions must be >= 1 for {task!r} (got {num_actions!r})")
        values["num_arrows"] = str(int(num_actions) - 1)
    try:
        return Prompt(t.system.format_map(values), t.user.format_map(values), version)
    except KeyError as exc:
        raise ValueError(f"template {task!r} needs {exc} which was not provided") from exc


