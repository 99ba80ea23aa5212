"""Attribution lines for the catalog models a dataset, export or evaluation shows.

Why: the Blend Swap CC-BY, Kator Legaz and Scopia catalogs are CC BY 3.0 (or its US
port), which requires crediting the author, the work, the licence and its link for
every model shown; Blend Swap CC-0 owes nothing, but is credited the same way (with
"no attribution required") so a listing is complete. Lines are sorted and deduplicated,
so the same set of models always gives the same text.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from compassnav.sim.assets.catalog import Catalog, CatalogModel

CHANGES = "resized to its catalog size and rendered"
"""What the project does to a model (CC BY 3.0 asks adaptations to say so)."""


@dataclass(frozen=True)
class Attribution:
    """Who made a model, in which catalog, under which licence."""

    model_id: str
    name: str
    creator: str
    catalog: str
    copyright: str
    licence: str
    licence_url: str
    required: bool
    spdx: str = ""  # the licence's SPDX id (CC0-1.0, CC-BY-3.0, CC-BY-3.0-US)

    def line(self) -> str:
        who = self.creator or self.copyright
        tail = "" if self.required else " (no attribution required)"
        return (f'"{self.name}" ({self.model_id}) by {who}, {self.catalog}, '
                f"{self.licence} {self.licence_url}{tail}; {CHANGES}")  # fmt: skip


def attribution(catalog: Catalog, model: CatalogModel) -> Attribution:
    info = catalog.info(model)
    lic = info.licence.licence
    return Attribution(model.id, model.name, model.creator, info.title, info.licence.copyright,
                       lic.title, lic.url, lic.attribution, lic.spdx)  # fmt: skip


def attribution_lines(catalog: Catalog, models: Iterable[CatalogModel]) -> list[str]:
    """One line per distinct model, sorted: the credits a card or report prints."""
    return sorted({attribution(catalog, m).line() for m in models})
