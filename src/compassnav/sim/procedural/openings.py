"""Doors and windows from the catalog, set in a catalog-furnished house's exterior walls.

A house gets one front door (in a hallway where it has one, else the living room) and
windows wherever an exterior wall's inner face is free: no piece taller than a window's
sill within ``WINDOW_FRONT_CLEARANCE_M`` of the wall, no piece at all within the door
clearance in front of the front door. Windows keep to the models the map gives each room
type (a bathroom a small window, a living room French windows), sills at the catalog's
elevation.

Why exterior walls only: the catalog's doors are closed leaves, and an interior door gap
the agent must pass stays open (as most doors stand in HM3D scans). Why a pass after the
furniture: an opening never moves a piece, so the furniture, episodes and grids are those
of the same house without openings. And what blocks stays the same too: each model is
squashed front to back into the wall's thickness (:func:`~compassnav.sim.assets.flatten.squashed`),
inside the wall box the grids already count as wall, with the outside beyond it, which
the grids block and treat as opaque anyway. So the navigable grid, the geodesics and the
view points are unchanged; only the picture is. The openings draw on their own seeded
stream, so adding them never changes a colour or a piece.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from compassnav.sim.assets.flatten import squashed, to_scene_mesh
from compassnav.sim.assets.library import AssetLibrary
from compassnav.sim.assets.loader import AssetMesh
from compassnav.sim.mesh import SceneMesh
from compassnav.sim.procedural.furniture import DOOR_CLEARANCE_DEPTH, Placed
from compassnav.sim.procedural.layout import Layout, WallSegment

FRONT_DOOR_ROOMS = ("hallway", "living_room")  # where the front door opens, by preference
OPENING_MARGIN_M = 0.3  # metres between an opening and the room's corner
OPENING_SIDE_GAP_M = 0.1  # metres between an opening and a piece (or another opening) beside it
WINDOW_FRONT_CLEARANCE_M = 0.5  # a piece this close to the wall and above the sill hides a window
FRONT_DOOR_CLEARANCE_M = DOOR_CLEARANCE_DEPTH  # kept free in front of the front door, as at inner doors
WINDOW_SPACING_M = 2.4  # at most one window per this much free wall
MAX_WINDOWS_PER_STRETCH = 3  # windows in one free stretch of wall, at most
MIN_HEAD_M = 0.1  # metres of wall kept above an opening's top
OPENING_TRIANGLES = 400
"""Level of detail of a door or window (at most the house's ``model_triangles``): flat
frames and sashes keep their shape at 400, only the muntins go (at the houses' 1500 the 25
models keep ~1,300 on average, and ten windows added half a house's triangles and up to
40% of its frame time)."""


@dataclass(frozen=True)
class Opening:
    """A catalog door or window in ``layout.walls[wall]``: it spans ``[lo, hi]`` along the
    wall's axis and ``[z0, z1]`` in height, its front facing the room (yaw ``facing``)."""

    wall: int
    kind: str  # "door" | "window"
    model: str
    lo: float
    hi: float
    z0: float
    z1: float
    facing: float


def _room_side(w: WallSegment) -> tuple[int, int] | None:
    """(room, side) of an exterior wall: the room on its one inner side, and +1 / -1 for
    that side's direction across the wall; None for an inner wall."""
    if (w.room_neg < 0) == (w.room_pos < 0):
        return None
    return (w.room_pos, 1) if w.room_pos >= 0 else (w.room_neg, -1)


def _facing(w: WallSegment, side: int) -> float:
    """The yaw of a front facing the room (the model's front is its +x)."""
    if w.axis == "x":  # the wall runs along x: the room is across y
        return math.pi / 2 if side > 0 else -math.pi / 2
    return 0.0 if side > 0 else math.pi


def _blocked(w: WallSegment, room: int, side: int, placed: list[Placed], depth: float, above: float) -> list[tuple[float, float]]:
    """Stretches along the wall hidden by a piece of ``room`` within ``depth`` of the wall's
    inner face and rising above ``above`` (widened by the side gap)."""
    face = w.line + side * w.thickness / 2
    out = []
    for p in placed:
        if p.room != room or p.top <= above:
            continue
        x0, y0, x1, y1 = p.box
        near, far = (y0, y1) if w.axis == "x" else (x0, x1)
        gap = near - face if side > 0 else face - far
        if gap < depth:
            lo, hi = (x0, x1) if w.axis == "x" else (y0, y1)
            out.append((lo - OPENING_SIDE_GAP_M, hi + OPENING_SIDE_GAP_M))
    return out


def _free(span: tuple[float, float], blocked: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """``span`` less the ``blocked`` stretches, as sorted disjoint stretches."""
    out, cursor = [], span[0]
    for lo, hi in sorted(blocked):
        if lo > cursor:
            out.append((cursor, min(lo, span[1])))
        cursor = max(cursor, hi)
    if cursor < span[1]:
        out.append((cursor, span[1]))
    return [(a, b) for a, b in out if b > a]


def _span(layout: Layout, w: WallSegment, room: int) -> tuple[float, float]:
    """Where an opening may go along ``w``: its stretch of the room's inner face, clear of
    the corners."""
    r = layout.rooms[room]
    lo, hi = (r.x0, r.x1) if w.axis == "x" else (r.y0, r.y1)
    inset = w.thickness / 2 + OPENING_MARGIN_M
    return max(lo + inset, w.lo), min(hi - inset, w.hi)


def _fits(library: AssetLibrary, model: str, wall_height: float) -> bool:
    m = library.model(model)
    return m.elevation + m.height <= wall_height - MIN_HEAD_M


def _opening(library: AssetLibrary, wall: int, kind: str, model: str, centre: float, facing: float) -> Opening:
    m = library.model(model)
    return Opening(wall, kind, model, centre - m.width / 2, centre + m.width / 2, m.elevation, m.elevation + m.height, facing)


def _front_door(rng: np.random.Generator, layout: Layout, placed: list[Placed], library: AssetLibrary,
                wall_height: float) -> Opening | None:  # fmt: skip
    """The front door: a fitting door model at a random free place of a random exterior
    wall of the preferred room type that has one (None where no wall has room)."""
    for kind in FRONT_DOOR_ROOMS:
        models = [e.id for e in library.openings("door", kind) if _fits(library, e.id, wall_height)]
        options = []
        for i, w in enumerate(layout.walls):
            rs = _room_side(w)
            if rs is None or layout.rooms[rs[0]].kind != kind:
                continue
            blocked = _blocked(w, rs[0], rs[1], placed, FRONT_DOOR_CLEARANCE_M, above=-math.inf)
            for lo, hi in _free(_span(layout, w, rs[0]), blocked):
                options += [(i, lo, hi, m) for m in models if library.model(m).width <= hi - lo]
        if options:
            i, lo, hi, model = options[int(rng.integers(len(options)))]
            half = library.model(model).width / 2
            centre = float(rng.uniform(lo + half, hi - half))
            return _opening(library, i, "door", model, centre, _facing(layout.walls[i], _room_side(layout.walls[i])[1]))  # type: ignore[index]
    return None


def place_openings(rng: np.random.Generator, layout: Layout, placed: list[Placed], library: AssetLibrary,
                   wall_height: float) -> list[Opening]:  # fmt: skip
    """The front door and the windows of a house furnished from ``library``, wall by wall
    (one window model a wall, spread evenly over each free stretch)."""
    door = _front_door(rng, layout, placed, library, wall_height)
    out = [door] if door is not None else []
    for i, w in enumerate(layout.walls):
        rs = _room_side(w)
        if rs is None:
            continue
        room, side = rs
        models = [e.id for e in library.openings("window", layout.rooms[room].kind) if _fits(library, e.id, wall_height)]
        taken = [(door.lo - OPENING_SIDE_GAP_M, door.hi + OPENING_SIDE_GAP_M)] if door is not None and door.wall == i else []
        for k in rng.permutation(len(models)):
            m = library.model(models[int(k)])
            free = _free(_span(layout, w, room), _blocked(w, room, side, placed, WINDOW_FRONT_CLEARANCE_M, m.elevation) + taken)
            stretches = [(lo, hi) for lo, hi in free if hi - lo >= m.width]
            for lo, hi in stretches:
                n = min(MAX_WINDOWS_PER_STRETCH, max(1, int((hi - lo) // WINDOW_SPACING_M)))
                while n > 1 and (hi - lo) / n - m.width < OPENING_SIDE_GAP_M:  # spread evenly: gaps of L/n - width
                    n -= 1
                out += [_opening(library, i, "window", m.id, lo + (j + 0.5) * (hi - lo) / n, _facing(w, side)) for j in range(n)]
            if stretches:
                break
    return out


def wall_boxes(w: WallSegment, openings: list[Opening], wall_height: float) -> list[tuple[WallSegment, float, float]]:
    """``w`` as (box, z0, z1) pieces around its ``openings``: the wall either side at full
    height, and below and above each opening."""
    out, cursor = [], w.lo
    for o in sorted(openings, key=lambda o: o.lo):
        if o.lo > cursor:
            out.append((replace(w, lo=cursor, hi=o.lo), 0.0, wall_height))
        piece = replace(w, lo=o.lo, hi=o.hi)
        if o.z0 > 0.0:
            out.append((piece, 0.0, o.z0))
        out.append((piece, o.z1, wall_height))
        cursor = o.hi
    if cursor < w.hi:
        out.append((replace(w, lo=cursor), 0.0, wall_height))
    return out


def cut_walls(walls: list[WallSegment], openings: list[Opening], wall_height: float) -> list[tuple[WallSegment, float, float]]:
    """Every wall of ``walls`` as :func:`wall_boxes` cuts it around the ``openings`` in it:
    the (box, z0, z1) pieces the structure's mesh draws."""
    cut: dict[int, list[Opening]] = {}
    for o in openings:
        cut.setdefault(o.wall, []).append(o)
    return [piece for i, w in enumerate(walls) for piece in wall_boxes(w, cut.get(i, []), wall_height)]


def solid_walls(walls: list[WallSegment], openings: list[Opening], wall_height: float) -> np.ndarray:
    """(K, 6) the wall boxes (x0, y0, z0, x1, y1, z1) of :func:`cut_walls` that stand from
    the floor to the ceiling: what hides a room's furniture from the next (the lintels over
    doorways and the wall below and above a window do not)."""
    boxes = [(*piece.box[:2], z0, *piece.box[2:], z1) for piece, z0, z1 in cut_walls(walls, openings, wall_height)
             if z0 <= 0.0 and z1 >= wall_height]  # fmt: skip
    return np.array(boxes, np.float64).reshape(-1, 6)


def _squashed(library: AssetLibrary, model: str, thickness: float) -> AssetMesh:
    """The model at the openings' level of detail squashed to ``thickness``, made once per
    library: its closed pieces are then worked out once, not once per window."""
    return library.derived(("squashed", model, thickness),
                           lambda: squashed(library.mesh(model, OPENING_TRIANGLES), thickness))


def opening_mesh(o: Opening, w: WallSegment, library: AssetLibrary) -> SceneMesh:
    """The opening's model squashed into the wall's thickness and set in its opening (part
    of the structure: instance 0, as the walls)."""
    mid = (o.lo + o.hi) / 2
    x, y = (mid, w.line) if w.axis == "x" else (w.line, mid)
    return to_scene_mesh(_squashed(library, o.model, w.thickness), 0, x, y, o.facing, o.z0)
