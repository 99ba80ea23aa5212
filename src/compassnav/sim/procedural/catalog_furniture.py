"""Catalog models for the placed furniture: which model a piece shows, at what size.

Why the model is picked before the piece is placed: the room planner checks walls, door
clearances, gaps and connectivity against a piece's footprint, so the footprint must be
the model's own. :class:`CatalogSizer` is the planner's :data:`~.furniture.Sizer`: for a
piece it draws (from the furniture stream, so the floor plan never moves) one of the
reviewed models mapped to the piece's category and room kind, and gives that model's
catalog size, scaled uniformly (proportions kept) by the factor nearest 1 that brings it
into the :class:`~.furniture.Spec`'s size range, within ``[MIN_SCALE, MAX_SCALE]``.

Which models may stand in for a piece: those that fit inside the spec's largest size at a
scale of at least ``MIN_SCALE`` (so a dining table is never squeezed into a coffee
table's place); among them, those that also reach the spec's smallest size within the
scale window are preferred (a dining table in a living room is a dining model, not an
enlarged coffee table). Where only the first kind exists (the catalog's TVs are flat
screens, the spec's a TV on a stand; its kitchen units are single modules, the spec's a
run) the model is shown at its own size, as large as the window allows. A piece whose
category or room has no mapped model keeps its primitive (``House.primitive_pieces``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from compassnav.sim.assets.library import AssetLibrary
from compassnav.sim.assets.mapping import MapEntry
from compassnav.sim.procedural.furniture import SPECS, Sized, Spec, primitive_size
from compassnav.sim.types import GOAL_CATEGORIES

MIN_SCALE = 0.75  # a model is shrunk at most to this (below it, it is another kind of piece)
MAX_SCALE = 1.25  # ... and enlarged at most to this
SIZE_DECIMALS = 3  # sizes are rounded to the millimetre, as the primitives' draws


@dataclass(frozen=True)
class Candidate:
    """A model that may stand in for a spec, at the scale it is shown at."""

    model: str
    scale: float
    size: tuple[float, float, float]
    elevation: float
    reaches: bool  # the scaled size lies within the spec's whole range


def fit_scale(model_size: tuple[float, float, float], spec: Spec) -> tuple[float, bool] | None:
    """(scale, reaches): the uniform scale nearest 1 within the window that keeps the
    model inside ``spec.size_max`` and brings it up to ``spec.size_min`` as far as the
    window allows; ``reaches`` where it gets there. None where fitting inside the largest
    size needs shrinking below ``MIN_SCALE``."""
    fits = min(hi / m for hi, m in zip(spec.size_max, model_size, strict=True))
    reach = max(lo / m for lo, m in zip(spec.size_min, model_size, strict=True))
    top = min(fits, MAX_SCALE)
    if top < MIN_SCALE:
        return None
    bottom = min(max(reach, MIN_SCALE), top)
    return float(np.clip(1.0, bottom, top)), reach <= top


@dataclass
class CatalogSizer:
    """The :data:`~.furniture.Sizer` of catalog-furnished houses over ``library``."""

    library: AssetLibrary
    _candidates: dict[tuple[str, str, str | None], tuple[Candidate, ...]] = field(default_factory=dict, repr=False)

    def _entries(self, spec: Spec, room_kind: str, use: str | None) -> tuple[MapEntry, ...]:
        if spec.category in GOAL_CATEGORIES:
            entries = self.library.goals(spec.category, room_kind)
        else:
            entries = self.library.distractors(spec.category, room_kind)
        return tuple(e for e in entries if use is None or e.use == use)

    def candidates(self, name: str, room_kind: str, use: str | None = None) -> tuple[Candidate, ...]:
        """The models that may stand in for spec ``name`` in ``room_kind`` (the preferred
        ones only, where any reaches the spec's range), in map order."""
        key = (name, room_kind, use)
        if key not in self._candidates:
            spec = SPECS[name]
            out = []
            for entry in self._entries(spec, room_kind, use):
                model = self.library.model(entry.id)
                size = model.size_m
                fitted = fit_scale(size, spec)
                if fitted is not None:
                    scale, reaches = fitted
                    scaled = tuple(round(v * scale, SIZE_DECIMALS) for v in size)
                    out.append(Candidate(entry.id, scale, scaled, model.elevation, reaches))  # type: ignore[arg-type]
            preferred = [c for c in out if c.reaches]
            self._candidates[key] = tuple(preferred or out)
        return self._candidates[key]

    def __call__(self, rng: np.random.Generator, name: str, room_kind: str, use: str | None = None) -> Sized:
        options = self.candidates(name, room_kind, use)
        if not options:
            return primitive_size(rng, name, room_kind, use)
        pick = options[int(rng.integers(len(options)))]
        return Sized(pick.size, pick.model, pick.scale, pick.elevation)
