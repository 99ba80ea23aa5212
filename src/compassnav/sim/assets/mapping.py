"""The reviewed map from catalog models to goal categories and distractors.

Why data, not code: which catalog model is a "toilet" was decided by looking at renders
(``review.contact_sheet``), and the reasons are comments in ``catalog_map.yaml``; code
only reads and checks it. Checks: every id exists in the installed catalogs, no id is
mapped twice or mapped and excluded, categories and room types are the declared ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

from compassnav.sim.assets.catalog import Catalog, CatalogModel
from compassnav.sim.assets.errors import AssetError
from compassnav.sim.types import GOAL_CATEGORIES

MAP_RESOURCE = "catalog_map.yaml"
CHAIR_USES = ("dining", "desk", "lounge")
OPENING_KINDS = ("door", "window")
"""What the ``openings`` section maps: catalog doors and windows, set in the walls."""
_SCHEMA = 1


@dataclass(frozen=True)
class MapEntry:
    """One mapped model: its catalog id, category, goal or distractor, the room types it
    suits, and for chairs where it stands (``dining`` / ``desk`` / ``lounge``)."""

    id: str
    category: str
    goal: bool
    rooms: tuple[str, ...]
    use: str | None = None


@dataclass(frozen=True)
class CatalogMap:
    """The whole map: furniture entries in file order, the declared vocabularies, the
    exclusions, and the doors and windows (``openings``: kept apart, since they are set in
    walls, never placed as furniture)."""

    entries: tuple[MapEntry, ...]
    room_types: tuple[str, ...]
    distractor_categories: tuple[str, ...]
    excluded: dict[str, str]
    openings: tuple[MapEntry, ...] = ()

    def goals(self, category: str) -> tuple[MapEntry, ...]:
        return tuple(e for e in self.entries if e.goal and e.category == category)

    def distractors(self, category: str, room: str | None = None) -> tuple[MapEntry, ...]:
        """Distractor entries of ``category``, only those suiting ``room`` if given."""
        return tuple(e for e in self.entries if not e.goal and e.category == category
                     and (room is None or room in e.rooms))  # fmt: skip

    def for_room(self, room: str) -> tuple[MapEntry, ...]:
        return tuple(e for e in self.entries if room in e.rooms)

    def openings_of(self, kind: str, room: str | None = None) -> tuple[MapEntry, ...]:
        """The doors or windows (``kind``) suiting ``room`` if given, in file order."""
        return tuple(e for e in self.openings if e.category == kind and (room is None or room in e.rooms))

    def models(self, catalog: Catalog) -> dict[str, CatalogModel]:
        """Mapped id -> catalog entry (openings included); raises naming the ids the
        catalog lacks, and an opening the catalog does not call a door or window."""
        by_id = catalog.by_id()
        every = self.entries + self.openings
        missing = [e.id for e in every if e.id not in by_id]
        if missing:
            raise AssetError(MAP_RESOURCE, f"{len(missing)} mapped ids are not in the installed "
                             f"catalogs (first: {missing[0]!r})")  # fmt: skip
        walled = [e.id for e in self.openings if not by_id[e.id].door_or_window]
        if walled:
            raise AssetError(MAP_RESOURCE, f"openings must be doorOrWindow models; {walled[0]!r} is not")
        return {e.id: by_id[e.id] for e in every}


def _entries(section: dict, goal: bool, categories: tuple[str, ...], rooms: tuple[str, ...], source: str) -> list[MapEntry]:
    out = []
    for category, items in (section or {}).items():
        if category not in categories:
            raise AssetError(source, f"unknown category {category!r} (declared: {', '.join(categories)})")
        for item in items or []:
            if not isinstance(item, dict) or not isinstance(item.get("id"), str):
                raise AssetError(source, f"{category}: entry {item!r} has no id")
            bad = [r for r in item.get("rooms", []) if r not in rooms]
            if not item.get("rooms") or bad:
                raise AssetError(source, f"{item['id']}: rooms {item.get('rooms')!r} not among {rooms}")
            use = item.get("use")
            if (category == "chair") != (use is not None) or (use is not None and use not in CHAIR_USES):
                raise AssetError(source, f"{item['id']}: use {use!r} (chairs need one of {CHAIR_USES})")
            out.append(MapEntry(item["id"], category, goal, tuple(item["rooms"]), use))
    return out


_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's safe loader where PyYAML was built with it (the same documents, ~10x faster:
the map is read by every process that furnishes a house), else the pure-Python one."""


def parse_catalog_map(text: str, source: str) -> CatalogMap:
    """A :class:`CatalogMap` from YAML text; ``source`` names it in errors."""
    try:
        data = yaml.load(text, Loader=_LOADER)  # noqa: S506  (a safe loader)
    except yaml.YAMLError as e:
        raise AssetError(source, f"not valid YAML ({e})") from e
    if not isinstance(data, dict) or data.get("schema") != _SCHEMA:
        raise AssetError(source, f"expected a mapping with schema: {_SCHEMA}")
    rooms = tuple(data.get("room_types") or ())
    distractor_categories = tuple(data.get("distractor_categories") or ())
    entries = _entries(data.get("goals"), True, GOAL_CATEGORIES, rooms, source)
    entries += _entries(data.get("distractors"), False, distractor_categories, rooms, source)
    openings = _entries(data.get("openings"), False, OPENING_KINDS, rooms, source)
    excluded = {item["id"]: item["reason"] for item in data.get("excluded") or []}
    seen: set[str] = set()
    for e in entries + openings:
        if e.id in seen:
            raise AssetError(source, f"{e.id} is mapped twice")
        if e.id in excluded:
            raise AssetError(source, f"{e.id} is both mapped and excluded ({excluded[e.id]})")
        seen.add(e.id)
    return CatalogMap(tuple(entries), rooms, distractor_categories, excluded, tuple(openings))


def load_catalog_map(path: Path | None = None) -> CatalogMap:
    """The map shipped with the package (``catalog_map.yaml``), or the one at ``path``."""
    if path is None:
        text = resources.files("compassnav.sim.assets").joinpath(MAP_RESOURCE).read_text(encoding="utf-8")
        return parse_catalog_map(text, MAP_RESOURCE)
    try:
        return parse_catalog_map(path.read_text(encoding="utf-8"), str(path))
    except OSError as e:
        raise AssetError(str(path), f"cannot read ({e.strerror or e})") from e
