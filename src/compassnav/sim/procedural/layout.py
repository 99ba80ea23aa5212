"""Seeded floor plans: typed rooms tiling a rectangular footprint, walls and door gaps.

The footprint is split recursively (guillotine cuts) into axis-aligned rooms, so rooms
tile it without gaps and every cut yields a shared wall. Room kinds are matched to room
sizes (the living room is large, bathrooms small), which is what makes the paper's
"use your prior knowledge about where items are typically located" meaningful. Doors are
a random spanning tree over wall adjacencies plus a few extra doors, so every room is
reachable and some houses have loops. All coordinates are multiples of ``QUANTUM`` so
shared edges compare exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from compassnav.sim.config import HouseConfig

ROOM_KINDS: tuple[str, ...] = (
    "living_room",
    "bedroom",
    "kitchen",
    "bathroom",
    "dining_room",
    "office",
    "hallway",
)

QUANTUM = 0.05  # metres: every layout coordinate is a multiple of this
AREA_PER_ROOM = (12.0, 22.0)  # m^2, drawn once per house
ASPECT_RANGE = (0.75, 1.35)  # footprint width / depth
MAX_SIDE = 24.0  # metres: houses fit in ~25 m x 25 m
MIN_ROOM_SIDE = 2.4  # metres: smallest room side (a bathroom with toilet and sink)
SPLIT_FRACTION = (0.35, 0.65)  # where a guillotine cut falls along the split side
DOOR_CORNER_MARGIN = 0.15  # metres between a door gap and the nearest wall junction
EXTRA_DOOR_PROB = 0.25  # chance of a door on an adjacency outside the spanning tree
MAX_LAYOUT_TRIES = 50
DOOR_HEIGHT = 2.05  # metres: lintel starts above this

# Required kinds first (every house has a living room, a bedroom and a bathroom, so
# sofas, TVs, beds and toilets can appear); then a kitchen from four rooms on.
REQUIRED_KINDS = ("living_room", "bedroom", "bathroom")
KITCHEN_FROM_ROOMS = 4
EXTRA_KIND_WEIGHTS = {
    "bedroom": 3.0,
    "bathroom": 0.8,
    "dining_room": 1.5,
    "office": 1.5,
    "hallway": 1.0,
}
KIND_CAP_SHARE = {"bathroom": 0.3, "hallway": 0.2}  # at most this share of a house's rooms
# Larger score -> gets a larger room (plus noise).
SIZE_PREFERENCE = {
    "living_room": 6.0,
    "dining_room": 4.0,
    "kitchen": 3.5,
    "bedroom": 3.0,
    "office": 2.5,
    "hallway": 2.0,
    "bathroom": 1.0,
}
SIZE_PREFERENCE_NOISE = 1.2


@dataclass(frozen=True)
class Room:
    """An axis-aligned room ``[x0, x1] x [y0, y1]`` (wall centre lines) of a given kind."""

    index: int
    kind: str
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.width * self.depth

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0)

    def contains(self, x: float, y: float) -> bool:
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1


@dataclass(frozen=True)
class Door:
    """A gap in the wall between rooms ``a`` and ``b``.

    ``axis`` is the direction the wall runs ("x": horizontal wall at y = ``line``,
    "y": vertical wall at x = ``line``); the gap spans ``[lo, hi]`` along that axis.
    """

    a: int
    b: int
    axis: str
    line: float
    lo: float
    hi: float

    @property
    def center(self) -> tuple[float, float]:
        mid = (self.lo + self.hi) / 2.0
        return (mid, self.line) if self.axis == "x" else (self.line, mid)


@dataclass(frozen=True)
class WallSegment:
    """A straight wall box plus which room lies on each side (-1 = outside)."""

    axis: str
    line: float
    lo: float  # box extent along the axis (already extended at free ends)
    hi: float
    thickness: float
    room_neg: int  # room on the -y (axis x) or -x (axis y) side
    room_pos: int

    @property
    def box(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of the wall's footprint."""
        h = self.thickness / 2.0
        if self.axis == "x":
            return (self.lo, self.line - h, self.hi, self.line + h)
        return (self.line - h, self.lo, self.line + h, self.hi)


@dataclass
class Layout:
    rooms: list[Room]
    doors: list[Door]
    walls: list[WallSegment]
    lintels: list[WallSegment] = field(default_factory=list)  # wall above each door gap
    footprint: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


def _q(v: float) -> float:
    """Snap to the layout quantum (keeps shared edges exactly equal)."""
    return round(v / QUANTUM) * QUANTUM


def _split_rects(rng: np.random.Generator, n_rooms: int, width: float, depth: float) -> list[tuple[float, float, float, float]] | None:
    """Guillotine-split the footprint into ``n_rooms`` rectangles (None if impossible)."""
    rects = [(0.0, 0.0, _q(width), _q(depth))]
    while len(rects) < n_rooms:
        splittable = [i for i, r in enumerate(rects) if max(r[2] - r[0], r[3] - r[1]) >= 2 * MIN_ROOM_SIDE]
        if not splittable:
            return None
        areas = np.array([(rects[i][2] - rects[i][0]) * (rects[i][3] - rects[i][1]) for i in splittable])
        pick = splittable[int(rng.choice(len(splittable), p=areas**2 / np.sum(areas**2)))]
        x0, y0, x1, y1 = rects.pop(pick)
        along_x = (x1 - x0) >= (y1 - y0)
        lo, hi = (x0, x1) if along_x else (y0, y1)
        cut = _q(lo + rng.uniform(*SPLIT_FRACTION) * (hi - lo))
        cut = min(max(cut, _q(lo + MIN_ROOM_SIDE)), _q(hi - MIN_ROOM_SIDE))
        if along_x:
            rects[pick:pick] = [(x0, y0, cut, y1), (cut, y0, x1, y1)]
        else:
            rects[pick:pick] = [(x0, y0, x1, cut), (x0, cut, x1, y1)]
    return rects


def _assign_kinds(rng: np.random.Generator, rects: list[tuple[float, float, float, float]]) -> list[str]:
    """Pick one kind per room and give larger rooms to kinds that are usually larger."""
    n = len(rects)
    kinds = list(REQUIRED_KINDS)
    if n >= KITCHEN_FROM_ROOMS:
        kinds.append("kitchen")
    names = list(EXTRA_KIND_WEIGHTS)
    weights = np.array([EXTRA_KIND_WEIGHTS[k] for k in names])
    while len(kinds) < n:
        kind = names[int(rng.choice(len(names), p=weights / weights.sum()))]
        if kinds.count(kind) < max(1, int(KIND_CAP_SHARE.get(kind, 1.0) * n)):
            kinds.append(kind)
    kinds = kinds[:n]
    scores = np.array([SIZE_PREFERENCE[k] for k in kinds]) + rng.normal(0.0, SIZE_PREFERENCE_NOISE, n)
    scores[kinds.index("living_room")] = math.inf  # the living room is always the largest
    areas = np.array([(r[2] - r[0]) * (r[3] - r[1]) for r in rects])
    out = [""] * n
    for kind_i, room_i in zip(np.argsort(-scores, kind="stable"), np.argsort(-areas, kind="stable"), strict=True):
        out[int(room_i)] = kinds[int(kind_i)]
    return out


def _shared_edge(a: Room, b: Room) -> tuple[str, float, float, float] | None:
    """(axis, line, lo, hi) of the wall two rooms share, or None."""
    eps = 1e-6
    for line_a, line_b in ((a.y1, b.y0), (a.y0, b.y1)):
        if abs(line_a - line_b) < eps:
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if hi - lo > eps:
                return ("x", line_a, lo, hi)
    for line_a, line_b in ((a.x1, b.x0), (a.x0, b.x1)):
        if abs(line_a - line_b) < eps:
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if hi - lo > eps:
                return ("y", line_a, lo, hi)
    return None


def _place_doors(rng: np.random.Generator, rooms: list[Room], config: HouseConfig) -> list[Door] | None:
    """Spanning tree (random Kruskal) over door-wide adjacencies plus extra doors."""
    need = config.door_width + 2 * DOOR_CORNER_MARGIN + config.wall_thickness
    edges = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            shared = _shared_edge(rooms[i], rooms[j])
            if shared is not None and shared[3] - shared[2] >= need:
                edges.append((i, j, shared))
    order = rng.permutation(len(edges))
    parent = list(range(len(rooms)))

    def find(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    doors = []
    for e in order:
        i, j, (axis, line, lo, hi) = edges[int(e)]
        joins = find(i) != find(j)
        if joins:
            parent[find(i)] = find(j)
        if joins or rng.random() < EXTRA_DOOR_PROB:
            margin = config.wall_thickness / 2 + DOOR_CORNER_MARGIN
            start = _q(rng.uniform(lo + margin, hi - margin - config.door_width))
            start = min(max(start, lo + margin), hi - margin - config.door_width)
            doors.append(Door(i, j, axis, line, start, start + config.door_width))
    if len({find(k) for k in range(len(rooms))}) != 1:
        return None
    return doors


def _walls_on_line(axis: str, line: float, rooms: list[Room], doors: list[Door], t: float) -> tuple[list[WallSegment], list[WallSegment]]:
    """Wall boxes along one grid line, split where the room on either side changes."""
    eps = 1e-6
    neg, pos = [], []  # (lo, hi, room index) of room edges lying on this line
    for r in rooms:
        lo, hi = (r.x0, r.x1) if axis == "x" else (r.y0, r.y1)
        near, far = (r.y0, r.y1) if axis == "x" else (r.x0, r.x1)
        if abs(far - line) < eps:
            neg.append((lo, hi, r.index))
        if abs(near - line) < eps:
            pos.append((lo, hi, r.index))
    gaps = [(d.lo, d.hi) for d in doors if d.axis == axis and abs(d.line - line) < eps]
    cuts = sorted({v for lo, hi, _ in neg + pos for v in (lo, hi)} | {v for g in gaps for v in g})

    def owner(spans: list[tuple[float, float, int]], mid: float) -> int:
        return next((k for lo, hi, k in spans if lo < mid < hi), -1)

    pieces = []
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
        mid = (lo + hi) / 2
        if any(g0 < mid < g1 for g0, g1 in gaps):
            continue
        rn, rp = owner(neg, mid), owner(pos, mid)
        if rn >= 0 or rp >= 0:
            pieces.append([lo, hi, rn, rp])
    walls = []
    for k, (lo, hi, rn, rp) in enumerate(pieces):
        # Extend by half the thickness at free ends (corners, T-junctions), not at door gaps
        # and not where the next piece continues the wall (avoids coplanar overlap).
        cont_lo = k > 0 and abs(pieces[k - 1][1] - lo) < eps
        cont_hi = k + 1 < len(pieces) and abs(pieces[k + 1][0] - hi) < eps
        at_gap_lo = any(abs(g1 - lo) < eps for _, g1 in gaps)
        at_gap_hi = any(abs(g0 - hi) < eps for g0, _ in gaps)
        lo_e = lo if (cont_lo or at_gap_lo) else lo - t / 2
        hi_e = hi if (cont_hi or at_gap_hi) else hi + t / 2
        walls.append(WallSegment(axis, line, lo_e, hi_e, t, rn, rp))
    lintels = [WallSegment(axis, line, g0, g1, t, -1, -1) for g0, g1 in gaps]
    return walls, lintels


def generate_layout(rng: np.random.Generator, config: HouseConfig) -> Layout:
    """A floor plan with ``config.min_rooms..config.max_rooms`` connected rooms."""
    for _ in range(MAX_LAYOUT_TRIES):
        n_rooms = int(rng.integers(config.min_rooms, config.max_rooms + 1))
        area = n_rooms * rng.uniform(*AREA_PER_ROOM)
        aspect = rng.uniform(*ASPECT_RANGE)
        width = min(math.sqrt(area * aspect), MAX_SIDE)
        depth = min(area / width, MAX_SIDE)
        rects = _split_rects(rng, n_rooms, width, depth)
        if rects is None:
            continue
        kinds = _assign_kinds(rng, rects)
        rooms = [Room(i, kinds[i], *(_q(v) for v in r)) for i, r in enumerate(rects)]
        doors = _place_doors(rng, rooms, config)
        if doors is None:
            continue
        t = config.wall_thickness
        xs = sorted({v for r in rooms for v in (r.x0, r.x1)})
        ys = sorted({v for r in rooms for v in (r.y0, r.y1)})
        walls, lintels = [], []
        for axis, lines in (("x", ys), ("y", xs)):
            for line in lines:
                w, lt = _walls_on_line(axis, line, rooms, doors, t)
                walls += w
                lintels += lt
        footprint = (0.0, 0.0, max(r.x1 for r in rooms), max(r.y1 for r in rooms))
        return Layout(rooms, doors, walls, lintels, footprint)
    raise RuntimeError(f"could not build a connected layout in {MAX_LAYOUT_TRIES} tries ({config!r})")
