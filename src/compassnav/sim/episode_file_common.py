"""What compassnav's readers of habitat episode files share: the error they raise, the one
reader of a file's JSON, the one-line message for a bad episode, and the category names.

:mod:`compassnav.sim.episode_files` (ObjectNav, and the writer) and
:mod:`compassnav.sim.iin_episode_files` (Instance-Image-Goal) both stand on this module, so
neither imports the other's internals; ``episode_files`` re-exports all of it.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from compassnav.sim.types import GOAL_CATEGORIES


class EpisodeFileError(ValueError):
    """An episode file is missing, unreadable or not in the expected layout."""


HABITAT_CATEGORY_NAMES: dict[str, str] = {"potted_plant": "plant"}
"""Our goal category -> its name in habitat's ObjectNav HM3D v2 files, where they differ
(habitat: chair, bed, plant, toilet, tv_monitor, sofa). Files carry habitat's names; the
rest of compassnav uses ours."""

_FROM_HABITAT: dict[str, str] = {v: k for k, v in HABITAT_CATEGORY_NAMES.items()}


def to_habitat_category(category: str) -> str:
    """The name habitat's files use for our goal category ``category``."""
    return HABITAT_CATEGORY_NAMES.get(category, category)


def from_habitat_category(name: str) -> str:
    """Our goal category for a file's category ``name`` (habitat's, or ours as older
    compassnav files wrote it); ValueError if it is no goal category."""
    category = _FROM_HABITAT.get(name, name)
    if category not in GOAL_CATEGORIES:
        expected = sorted({to_habitat_category(c) for c in GOAL_CATEGORIES})
        raise ValueError(f"unknown object category {name!r}; expected one of {expected}")
    return category


def read_document(path: str | Path) -> dict:
    """The JSON object of episode file ``path`` (gzip-compressed, with an ``episodes`` list),
    or an :class:`EpisodeFileError` naming the file: the one reader of every layout."""
    path = Path(path)
    if not path.is_file():
        raise EpisodeFileError(f"episode file {str(path)!r} does not exist")
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise EpisodeFileError(
            f"episode file {str(path)!r} is not gzip-compressed JSON: {exc}"
        ) from exc
    except json.JSONDecodeError as exc:
        raise EpisodeFileError(f"episode file {str(path)!r} is not valid JSON: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        raise EpisodeFileError(f"episode file {str(path)!r} has no 'episodes' list")
    return doc


def episode_error(path: Path, index: int, raw: object, exc: Exception) -> EpisodeFileError:
    """One line for what went wrong reading the episode at ``index`` of ``path``: the file,
    the episode (its id where it has one, and its index) and the problem, never a traceback."""
    what = f"missing key {exc.args[0]!r}" if isinstance(exc, KeyError) else str(exc)
    label = (f"episode {raw['episode_id']!r} (index {index})" if isinstance(raw, dict) and "episode_id" in raw
             else f"episode at index {index}")
    return EpisodeFileError(f"episode file {str(path)!r}, {label}: {what}")


def optional_mapping(raw: dict, key: str) -> dict:
    """``raw[key]`` when it is an object, ``{}`` when absent or null; anything else is an error."""
    value = raw.get(key)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{key!r} must be a JSON object, got {type(value).__name__}")
    return value


__all__ = [
    "HABITAT_CATEGORY_NAMES",
    "EpisodeFileError",
    "episode_error",
    "from_habitat_category",
    "optional_mapping",
    "read_document",
    "to_habitat_category",
]
