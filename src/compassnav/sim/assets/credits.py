"""The credits of what a dataset, an export or an evaluation run shows (issue 19, item 5).

Why: CC BY 3.0 (the Blend Swap CC-BY, Kator Legaz and Scopia catalogs) requires crediting
the author, the work, the licence and its link for every model shown, so whatever
publishes frames of catalog houses lists the models those houses show:

- a dataset's manifest holds ``attribution`` (:func:`credits_record`): one entry per
  model (name, creator, catalog, SPDX licence, whether credit is owed, the credit line),
  the union of its shard entries' ``models`` (the models of the scenes the shard's samples
  were drawn in), so a resumed run lists exactly the models of the shards it keeps; the
  same text as Markdown is ``ATTRIBUTION.md`` beside the manifest
  (:func:`attribution_markdown`), written atomically just before each manifest, so a kill
  between the two leaves it listing at least what the manifest does;
- an export copies that section into its card and refuses a catalog dataset whose list is
  missing or does not cover its shards (:func:`missing_credits`);
- an evaluation run's ``results.json`` and ``ATTRIBUTION.md`` list the models of the
  scenes it evaluated, and its report shows them.

The models of a scene come from the house the simulator built to load it
(:func:`scene_models`), never from building it again. Houses of the procedural
primitives show no third-party model: their record lists nothing and says so
(:data:`NO_MODELS`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

ATTRIBUTION_FILE = "ATTRIBUTION.md"
"""The credits as Markdown, beside a dataset's manifest, in an export and in a run directory."""
ATTRIBUTION_KEY = "attribution"
"""The manifest's (and ``results.json``'s) credits record."""
NO_MODELS = "procedural primitives: no third-party models"
CATALOG_NOTE = ("Models from the Sweet Home 3D furniture catalogs; every one shown is credited below, "
                "and CC BY ones must keep their credit wherever these images are published")
ENTRY_KEYS = ("id", "name", "creator", "catalog", "licence", "licence_url", "attribution_required", "credit")


def is_catalog(source: object) -> bool:
    """Whether an asset-source record names catalogs (``None``: recorded before sources were, the primitives)."""
    return isinstance(source, Mapping) and source.get("kind") not in (None, "primitives")


def scene_models(sim: object, scene_id: str) -> tuple[str, ...]:
    """The catalog models ``scene_id``'s house shows, from the simulator that loaded it
    (``sim.scene_models``: the procedural simulator answers from its house cache); a
    backend without catalog houses shows none."""
    getter = getattr(sim, "scene_models", None)
    return tuple(getter(scene_id)) if callable(getter) else ()


def credits_record(source: object, model_ids: Iterable[str]) -> dict[str, Any]:
    """JSON-ready credits of ``model_ids`` (any order, repeats allowed) shown by houses
    furnished from ``source`` (an asset-source record). Raises ``ValueError`` for models
    listed under the primitives, or models of catalogs other than the installed ones."""
    ids = sorted(set(model_ids))
    if not is_catalog(source):
        if ids:
            raise ValueError(f"{len(ids)} catalog models (first {ids[0]!r}) listed for houses of the procedural primitives")
        return {"kind": "primitives", "note": NO_MODELS, "models": []}
    entries: list[dict[str, Any]] = []
    if ids:
        from compassnav.sim.assets.source import check_installed_source, furniture_library  # noqa: PLC0415  (reads the catalogs)

        mix = check_installed_source(source)
        if mix:
            raise ValueError(f"cannot credit the models: {mix}")
        library = furniture_library("auto", None)  # credits need the entries, not the meshes
        assert library is not None  # the installed source matched a catalog one
        for a in library.attributions(ids):
            entries.append({"id": a.model_id, "name": a.name, "creator": a.creator or a.copyright, "catalog": a.catalog,
                            "licence": a.spdx, "licence_url": a.licence_url, "attribution_required": a.required,
                            "credit": a.line()})  # fmt: skip
    return {"kind": str(source["kind"]), "note": CATALOG_NOTE, "models": entries}  # type: ignore[index]


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def attribution_markdown(record: Mapping[str, Any], level: int = 1) -> str:
    """The record as Markdown: a heading at ``level``, the note, a table of the models and
    their credit lines (a dataset's ``ATTRIBUTION.md``; a card's section with ``level=2``)."""
    head = "#" * level
    lines = [f"{head} Attribution", "", f"{record.get('note', '')}."]
    models = list(record.get("models") or [])
    if models:
        lines += ["", "| Model | Name | Creator | Catalog | Licence |", "|---|---|---|---|---|"]
        lines += [f"| {_cell(m['id'])} | {_cell(m['name'])} | {_cell(m['creator'])} | {_cell(m['catalog'])} | "
                  f"{_cell(m['licence'])} |" for m in models]  # fmt: skip
        lines += ["", f"{head}# Credits", ""] + [f"- {m['credit']}" for m in models]
    elif is_catalog(record):
        lines += ["", "No catalog model is shown."]
    return "\n".join(lines) + "\n"


def shard_models(manifest: Mapping[str, Any]) -> set[str] | None:
    """The union of the shard entries' ``models`` (``None`` if a shard does not record them)."""
    out: set[str] = set()
    for shard in manifest.get("shards") or []:
        if not isinstance(shard.get("models"), list):
            return None
        out.update(shard["models"])
    return out


def missing_credits(manifest: Mapping[str, Any], data_dir: Path | None = None) -> str | None:
    """Why a dataset cannot be published with its credits (``None`` where it can): a
    catalog dataset must list every model its shards show, each with its creator and
    licence (and a credit line where one is owed), and (with ``data_dir``) keep the same
    list in its ``ATTRIBUTION.md``. A dataset of the primitives needs nothing."""
    source = (manifest.get("environment") or {}).get("asset_source")
    if not is_catalog(source):
        return None
    fix = "resume it with this version (--resume) to record them"
    record = manifest.get(ATTRIBUTION_KEY)
    if not isinstance(record, Mapping) or not isinstance(record.get("models"), list):
        return f"its houses were furnished from catalogs but its manifest lists no attribution of the models shown; {fix}"
    shown = shard_models(manifest)
    if shown is None:
        return f"a shard of it does not record the models its houses show; {fix}"
    listed = {m.get("id") for m in record["models"] if isinstance(m, Mapping)}
    if shown - listed:
        first = sorted(shown - listed)[0]
        return f"its attribution lacks {len(shown - listed)} of the models its shards show (first {first!r}); {fix}"
    for m in record["models"]:
        if not isinstance(m, Mapping) or any(m.get(k) in (None, "") for k in ENTRY_KEYS):
            return f"its attribution entry {m!r} lacks a creator, catalog, licence or credit; {fix}"
    if data_dir is not None:
        path = Path(data_dir) / ATTRIBUTION_FILE
        if not path.is_file():
            return f"its {ATTRIBUTION_FILE} is missing; {fix}"
        if path.read_text(encoding="utf-8") != attribution_markdown(record):
            return f"its {ATTRIBUTION_FILE} differs from its manifest's attribution (edited?); {fix}"
    return None
