"""Furniture placement by room-type priors.

Each room kind has a prior: which furniture it holds, how likely, how many (beds in
bedrooms, toilets in bathrooms, sofas facing TVs in living rooms, chairs around tables
and at desks, plants anywhere). Placements are axis-aligned (yaw a multiple of 90
degrees) and are accepted only if they stay inside the room (so never intersect walls),
keep a clearance zone on both sides of every door free, keep a gap to other furniture,
and leave the room's free space (eroded by the agent radius) connected: all of the
room's doors lie in one component that holds nearly all of its free space. A rejected
placement is retried a few times and then skipped, so houses are always valid.

A piece's size comes from a :data:`Sizer`: by default drawn from its :class:`Spec`'s
ranges (the procedural primitives); ``procedural.catalog_furniture`` picks a catalog
model instead and gives that model's own size, so the checks above hold for the model.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from compassnav.sim.procedural.layout import Door, Layout, Room

DISTRACTOR_CATEGORIES: tuple[str, ...] = (
    "table", "desk", "cabinet", "counter", "bathtub", "sink", "shelf", "wardrobe", "fridge", "lamp",
)

WALL_GAP = 0.02  # metres between furniture and the wall face
FURNITURE_GAP = 0.06  # metres between two pieces of furniture
CENTER_WALL_CLEARANCE = 0.7  # free-standing furniture keeps this from walls
DOOR_CLEARANCE_DEPTH = 0.9  # metres kept free in front of / behind each door
DOOR_CLEARANCE_SIDE = 0.15  # ... and this much wider than the gap on each side
POCKET_FRACTION = 0.04  # a room may lose at most this share of free space to pockets
PLACEMENT_TRIES = 12
REQUIRED_TRIES = 40  # for pieces a room kind always has (bed, toilet, counter, ...)
CHAIR_SPACING = 0.62  # metres of table edge per chair
CHAIR_END_PROB = 0.5  # chance of chairs at the table ends too
CORNER_PROB = 0.6  # "corner" pieces sit at a wall end with this probability
TABLE_CENTER_PROB = 0.85  # dining tables stand free (chairs all round), else against a wall
TV_ALONG_JITTER = 0.2  # metres: a TV sits roughly opposite the sofa, not exactly
CHAIR_SETBACK = 0.01  # metres beyond the furniture gap between a chair and its table


@dataclass(frozen=True)
class Spec:
    """A furniture kind: category, model, size ranges (depth, width, height) and placement.

    ``depth`` is along the direction the piece faces (local x), ``width`` along local y.
    ``blocks_sight``: tall and opaque at camera height (shelves, wardrobes), so it breaks
    the line of sight used for goal view points.
    """

    category: str
    model: str
    size_min: tuple[float, float, float]
    size_max: tuple[float, float, float]
    placement: str  # wall | corner | center | table_set | desk_set
    blocks_sight: bool = False


SPECS: dict[str, Spec] = {
    "bed": Spec("bed", "bed", (1.95, 0.95, 0.9), (2.15, 1.8, 1.2), "wall"),
    "sofa": Spec("sofa", "sofa", (0.85, 1.6, 0.8), (1.0, 2.4, 0.95), "wall"),
    "tv_monitor": Spec("tv_monitor", "tv_monitor", (0.35, 0.8, 1.15), (0.45, 1.5, 1.5), "wall", True),
    "toilet": Spec("toilet", "toilet", (0.62, 0.38, 0.75), (0.72, 0.45, 0.85), "wall"),
    "chair": Spec("chair", "chair", (0.45, 0.42, 0.82), (0.55, 0.5, 1.0), "wall"),
    "potted_plant": Spec("potted_plant", "potted_plant", (0.4, 0.4, 0.6), (0.7, 0.7, 1.5), "corner"),
    "dining_table": Spec("table", "table", (0.8, 1.2, 0.72), (1.0, 2.0, 0.78), "table_set"),
    "coffee_table": Spec("table", "table", (0.5, 0.9, 0.38), (0.7, 1.3, 0.48), "center"),
    "desk": Spec("desk", "desk", (0.55, 1.0, 0.72), (0.75, 1.6, 0.78), "desk_set"),
    "cabinet": Spec("cabinet", "cabinet", (0.4, 0.6, 0.6), (0.5, 1.2, 0.95), "wall"),
    "nightstand": Spec("cabinet", "cabinet", (0.38, 0.4, 0.45), (0.45, 0.55, 0.6), "wall"),
    "counter": Spec("counter", "counter", (0.6, 1.4, 0.88), (0.65, 2.8, 0.92), "wall"),
    "bathtub": Spec("bathtub", "bathtub", (0.7, 1.5, 0.5), (0.8, 1.75, 0.6), "wall"),
    "sink": Spec("sink", "sink", (0.45, 0.5, 0.82), (0.55, 0.65, 0.9), "wall"),
    "shelf": Spec("shelf", "shelf", (0.3, 0.7, 1.5), (0.4, 1.2, 2.0), "corner", True),
    "wardrobe": Spec("wardrobe", "wardrobe", (0.55, 1.0, 1.9), (0.65, 1.8, 2.2), "wall", True),
    "fridge": Spec("fridge", "fridge", (0.62, 0.6, 1.7), (0.72, 0.8, 1.9), "corner", True),
    "lamp": Spec("lamp", "lamp", (0.35, 0.35, 1.4), (0.45, 0.45, 1.7), "corner"),
}

# room kind -> [(spec name, probability, (min count, max count))], placed in this order
ROOM_PRIORS: dict[str, list[tuple[str, float, tuple[int, int]]]] = {
    "living_room": [
        ("sofa", 1.0, (1, 2)), ("tv_monitor", 0.9, (1, 1)), ("coffee_table", 0.6, (1, 1)),
        ("dining_table", 0.25, (1, 1)), ("shelf", 0.5, (1, 2)), ("cabinet", 0.4, (1, 1)),
        ("potted_plant", 0.7, (1, 2)), ("lamp", 0.4, (1, 1)),
    ],
    "bedroom": [
        ("bed", 1.0, (1, 1)), ("nightstand", 0.7, (1, 2)), ("wardrobe", 0.7, (1, 1)),
        ("desk", 0.3, (1, 1)), ("tv_monitor", 0.25, (1, 1)), ("shelf", 0.3, (1, 1)),
        ("potted_plant", 0.35, (1, 1)), ("lamp", 0.3, (1, 1)),
    ],
    "kitchen": [
        ("counter", 1.0, (1, 2)), ("fridge", 0.9, (1, 1)), ("dining_table", 0.55, (1, 1)),
        ("cabinet", 0.4, (1, 1)), ("potted_plant", 0.25, (1, 1)),
    ],
    "bathroom": [
        ("toilet", 1.0, (1, 1)), ("sink", 0.9, (1, 1)), ("bathtub", 0.6, (1, 1)),
        ("cabinet", 0.3, (1, 1)), ("potted_plant", 0.15, (1, 1)),
    ],
    "dining_room": [
        ("dining_table", 1.0, (1, 1)), ("cabinet", 0.6, (1, 2)), ("shelf", 0.3, (1, 1)),
        ("potted_plant", 0.6, (1, 2)), ("lamp", 0.3, (1, 1)),
    ],
    "office": [
        ("desk", 1.0, (1, 2)), ("shelf", 0.8, (1, 2)), ("cabinet", 0.4, (1, 1)),
        ("sofa", 0.2, (1, 1)), ("tv_monitor", 0.2, (1, 1)), ("potted_plant", 0.45, (1, 1)),
        ("lamp", 0.3, (1, 1)),
    ],
    "hallway": [
        ("potted_plant", 0.55, (1, 2)), ("cabinet", 0.35, (1, 1)), ("shelf", 0.25, (1, 1)),
    ],
}

# yaw index k -> facing direction (yaw = k * pi/2); wall side k faces this way
_FACING = ((1, 0), (0, 1), (-1, 0), (0, -1))


@dataclass(frozen=True)
class Sized:
    """A piece's size (depth, width, height) and, where a catalog model gives it, that
    model's id, the uniform scale it is shown at and the height its base hangs at (the
    catalog's elevation: a wall TV's)."""

    size: tuple[float, float, float]
    model: str | None = None
    scale: float = 1.0
    elevation: float = 0.0


Sizer = Callable[[np.random.Generator, str, str, "str | None"], Sized]
"""``sizer(rng, spec name, room kind, chair use)`` -> the piece's :class:`Sized`. The
chair use is ``"dining"`` around tables and ``"desk"`` at desks (else None)."""


@dataclass
class Placed:
    """One accepted piece: centre, yaw index (yaw = k * pi / 2) and size (depth, width, h);
    ``model`` / ``scale`` / ``elevation``: the catalog model shown there (None: the primitive)."""

    spec_name: str
    room: int
    x: float
    y: float
    k: int
    size: tuple[float, float, float]
    model: str | None = None
    scale: float = 1.0
    elevation: float = 0.0

    @property
    def top(self) -> float:
        """Height of the piece's top above the floor."""
        return self.elevation + self.size[2]

    @property
    def spec(self) -> Spec:
        return SPECS[self.spec_name]

    @property
    def category(self) -> str:
        return self.spec.category

    @property
    def yaw(self) -> float:
        return math.atan2(_FACING[self.k][1], _FACING[self.k][0])

    @property
    def half_extents(self) -> tuple[float, float]:
        d, w, _ = self.size
        return (d / 2, w / 2) if self.k % 2 == 0 else (w / 2, d / 2)

    @property
    def box(self) -> tuple[float, float, float, float]:
        hx, hy = self.half_extents
        return (self.x - hx, self.y - hy, self.x + hx, self.y + hy)

    def corners(self) -> np.ndarray:
        x0, y0, x1, y1 = self.box
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def _overlap(a: tuple[float, float, float, float], b: tuple[float, float, float, float], gap: float = 0.0) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


def door_clearance(door: Door, wall_thickness: float) -> tuple[float, float, float, float]:
    """The box on both sides of a door gap that furniture must leave free."""
    reach = wall_thickness / 2 + DOOR_CLEARANCE_DEPTH
    lo, hi = door.lo - DOOR_CLEARANCE_SIDE, door.hi + DOOR_CLEARANCE_SIDE
    if door.axis == "x":
        return (lo, door.line - reach, hi, door.line + reach)
    return (door.line - reach, lo, door.line + reach, hi)


class RoomPlanner:
    """Places furniture in one room, checking walls, doors, gaps and connectivity."""

    def __init__(self, room: Room, doors: list[Door], wall_thickness: float, agent_radius: float, cell: float):
        inset = wall_thickness / 2 + WALL_GAP
        self.room = room
        self.inner = (room.x0 + inset, room.y0 + inset, room.x1 - inset, room.y1 - inset)
        self.door_boxes = [door_clearance(d, wall_thickness) for d in doors]
        # One cell more than the agent radius: then the room's free space here is a subset
        # of the final navigable grid (which corrects the rasterisation by half a cell),
        # so connectivity proven here holds there too.
        self.radius = agent_radius + cell
        self.cell = cell
        # room-local connectivity grid over the room interior
        x0, y0, x1, y1 = self.inner
        self.shape = (max(int((y1 - y0) / cell), 1), max(int((x1 - x0) / cell), 1))
        self.blocked = np.zeros(self.shape, dtype=bool)
        k = int(math.ceil(self.radius / cell))  # the band along the walls the agent cannot enter
        self.blocked[:k, :] = self.blocked[-k:, :] = True
        self.blocked[:, :k] = self.blocked[:, -k:] = True
        self.seeds = []
        edge = int(math.ceil(self.radius / cell))  # first cell row clear of the wall
        for d in doors:  # a cell just inside the room in front of each door
            i, j = self._cell(*d.center)
            self.seeds.append((min(max(i, edge), self.shape[0] - 1 - edge), min(max(j, edge), self.shape[1] - 1 - edge)))
        self.placed: list[Placed] = []

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        i = int((y - self.inner[1]) / self.cell)
        j = int((x - self.inner[0]) / self.cell)
        return (min(max(i, 0), self.shape[0] - 1), min(max(j, 0), self.shape[1] - 1))

    def _paint(self, grid: np.ndarray, box: tuple[float, float, float, float], grow: float) -> None:
        """Mark every cell that comes within ``grow`` of ``box`` (conservatively, whole cells)."""
        ox, oy = self.inner[0], self.inner[1]
        j0 = int(math.floor((box[0] - grow - ox) / self.cell))
        j1 = int(math.ceil((box[2] + grow - ox) / self.cell))
        i0 = int(math.floor((box[1] - grow - oy) / self.cell))
        i1 = int(math.ceil((box[3] + grow - oy) / self.cell))
        grid[max(i0, 0):max(i1, 0), max(j0, 0):max(j1, 0)] = True

    def _fits(self, p: Placed) -> bool:
        box = p.box
        x0, y0, x1, y1 = self.inner
        if box[0] < x0 - 1e-9 or box[1] < y0 - 1e-9 or box[2] > x1 + 1e-9 or box[3] > y1 + 1e-9:
            return False
        if any(_overlap(box, d) for d in self.door_boxes):
            return False
        if any(_overlap(box, q.box, FURNITURE_GAP) for q in self.placed):
            return False
        trial = self.blocked.copy()
        self._paint(trial, box, self.radius)
        if any(trial[s] for s in self.seeds):
            return False
        labels, n = ndimage.label(~trial)
        if n == 0:
            return False
        counts = np.bincount(labels.ravel())
        seed_labels = {int(labels[s]) for s in self.seeds} or {int(np.argmax(counts[1:]) + 1)}
        if len(seed_labels) != 1:
            return False
        main = counts[seed_labels.pop()]
        if main < (1.0 - POCKET_FRACTION) * (counts[1:].sum()):
            return False
        self.blocked = trial
        return True

    def try_add(self, p: Placed) -> bool:
        if self._fits(p):
            self.placed.append(p)
            return True
        return False

    # ---- candidate generators -------------------------------------------------------
    def against_wall(self, rng: np.random.Generator, name: str, size: tuple[float, float, float], side: int | None = None, corner: bool = False, along: float | None = None) -> Placed | None:
        """Back to a wall, facing into the room; ``side`` k means facing _FACING[k]."""
        k = int(rng.integers(4)) if side is None else side
        d, w, _ = size
        x0, y0, x1, y1 = self.inner
        fx, fy = _FACING[k]
        if fx:  # wall is vertical, piece runs along y
            lo, hi = y0 + w / 2, y1 - w / 2
            x = x0 + d / 2 if fx > 0 else x1 - d / 2
        else:
            lo, hi = x0 + w / 2, x1 - w / 2
            y = y0 + d / 2 if fy > 0 else y1 - d / 2
        if hi < lo:
            return None
        if along is not None:
            t = min(max(along, lo), hi)
        elif corner and rng.random() < CORNER_PROB:
            t = lo if rng.random() < 0.5 else hi
        else:
            t = rng.uniform(lo, hi)
        if fx:
            return Placed(name, self.room.index, x, t, k, size)
        return Placed(name, self.room.index, t, y, k, size)

    def in_center(self, rng: np.random.Generator, name: str, size: tuple[float, float, float]) -> Placed | None:
        x0, y0, x1, y1 = self.inner
        # long side of the piece along the long side of the room
        k = (1 if self.room.width >= self.room.depth else 0) + 2 * int(rng.integers(2))
        p = Placed(name, self.room.index, 0.0, 0.0, k, size)
        hx, hy = p.half_extents
        m = CENTER_WALL_CLEARANCE
        lo_x, hi_x, lo_y, hi_y = x0 + m + hx, x1 - m - hx, y0 + m + hy, y1 - m - hy
        if hi_x < lo_x or hi_y < lo_y:
            return None
        p.x = rng.uniform(lo_x, hi_x)
        p.y = rng.uniform(lo_y, hi_y)
        return p


def draw_size(rng: np.random.Generator, spec: Spec) -> tuple[float, float, float]:
    lo, hi = np.array(spec.size_min), np.array(spec.size_max)
    return tuple(float(v) for v in np.round(lo + rng.random(3) * (hi - lo), 3))  # type: ignore[return-value]


def primitive_size(rng: np.random.Generator, name: str, room_kind: str, use: str | None = None) -> Sized:
    """The default :data:`Sizer`: a size drawn from the spec's ranges, no model."""
    return Sized(draw_size(rng, SPECS[name]))


def _piece(name: str, room: int, x: float, y: float, k: int, sized: Sized) -> Placed:
    return Placed(name, room, x, y, k, sized.size, sized.model, sized.scale, sized.elevation)


def _chairs_around(planner: RoomPlanner, rng: np.random.Generator, table: Placed, sizer: Sizer) -> None:
    """Chairs along both long sides (and maybe the ends) of a table, facing it (one
    size, so one model, for the whole set)."""
    d, w, _ = table.size
    chair_sized = sizer(rng, "chair", planner.room.kind, "dining")
    chair = chair_sized.size
    per_side = max(1, int(w // CHAIR_SPACING))
    tfx, tfy = _FACING[table.k]
    lx, ly = -tfy, tfx  # the table's local y axis in world
    spots = []
    off = d / 2 + FURNITURE_GAP + CHAIR_SETBACK + chair[0] / 2
    for side in (1, -1):
        for s in range(per_side):
            t = (s + 0.5) / per_side * w - w / 2
            spots.append((side * off * tfx + t * lx, side * off * tfy + t * ly, (table.k + (2 if side > 0 else 0)) % 4))
    if rng.random() < CHAIR_END_PROB:
        off_end = w / 2 + FURNITURE_GAP + CHAIR_SETBACK + chair[0] / 2
        for side in (1, -1):
            spots.append((side * off_end * lx, side * off_end * ly, (table.k + (3 if side > 0 else 1)) % 4))
    for dx, dy, k in spots:
        planner.try_add(_piece("chair", planner.room.index, table.x + dx, table.y + dy, k, chair_sized))


def _place_one(planner: RoomPlanner, rng: np.random.Generator, name: str, tries: int, sizer: Sizer) -> Placed | None:
    spec = SPECS[name]
    for _ in range(tries):
        sized = sizer(rng, name, planner.room.kind, None)
        size = sized.size
        cand = None
        if spec.placement == "center" or (spec.placement == "table_set" and rng.random() < TABLE_CENTER_PROB):
            cand = planner.in_center(rng, name, size)
        if cand is None and name == "tv_monitor":
            sofa = next((p for p in planner.placed if p.category == "sofa"), None)
            if sofa is not None:  # face the sofa from the opposite wall
                along = sofa.y if sofa.k % 2 == 0 else sofa.x
                cand = planner.against_wall(rng, name, size, side=(sofa.k + 2) % 4, along=along + rng.normal(0, TV_ALONG_JITTER))
        if cand is None:
            cand = planner.against_wall(rng, name, size, corner=spec.placement == "corner")
        if cand is not None:
            cand.model, cand.scale, cand.elevation = sized.model, sized.scale, sized.elevation
        if cand is not None and planner.try_add(cand):
            if spec.placement == "table_set":
                _chairs_around(planner, rng, cand, sizer)
            elif spec.placement == "desk_set":
                chair_sized = sizer(rng, "chair", planner.room.kind, "desk")
                fx, fy = _FACING[cand.k]
                off = cand.size[0] / 2 + FURNITURE_GAP + CHAIR_SETBACK + chair_sized.size[0] / 2
                planner.try_add(_piece("chair", cand.room, cand.x + fx * off, cand.y + fy * off, (cand.k + 2) % 4, chair_sized))
            return cand
    return None


def place_furniture(rng: np.random.Generator, layout: Layout, wall_thickness: float, agent_radius: float, cell: float,
                    sizer: Sizer = primitive_size) -> list[Placed]:
    """Furniture for every room of ``layout`` by its kind's prior, in room order, each
    piece sized by ``sizer`` (default: the primitives' ranges)."""
    out: list[Placed] = []
    for room in layout.rooms:
        doors = [d for d in layout.doors if room.index in (d.a, d.b)]
        planner = RoomPlanner(room, doors, wall_thickness, agent_radius, cell)
        for name, prob, (lo, hi) in ROOM_PRIORS[room.kind]:
            if rng.random() >= prob:
                continue
            for _ in range(int(rng.integers(lo, hi + 1))):
                _place_one(planner, rng, name, REQUIRED_TRIES if prob >= 1.0 else PLACEMENT_TRIES, sizer)
        out.extend(planner.placed)
    return out
