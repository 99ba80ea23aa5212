"""Furniture models built from primitives, detailed enough to tell categories apart.

Every builder takes ``(rng, size)`` with ``size = (depth, width, height)`` and returns a
:class:`PartList` in the object's local frame: centred on the origin, standing on z = 0,
facing +x (the back is at x = -depth / 2). The distinguishing parts follow the issue:
chair legs + seat + backrest, sofa base + arms + back + cushions, bed frame + mattress +
headboard + pillows, toilet bowl + seat + tank, pot + stem + foliage, screen with a bezel
on a stand. Colours and proportions vary per instance through ``rng``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from compassnav.sim.mesh import Material
from compassnav.sim.procedural.primitives import (
    PartList,
    box_from_bottom,
    cone,
    cylinder,
    frustum,
    sphere,
)

Color = tuple[int, int, int]
COLOR_JITTER = 14  # +- per channel per instance

WOODS: tuple[Color, ...] = ((150, 105, 65), (110, 75, 45), (190, 150, 100), (80, 55, 35), (205, 180, 140))
FABRICS: tuple[Color, ...] = ((70, 90, 140), (140, 60, 55), (90, 120, 80), (120, 120, 125), (180, 160, 120), (60, 60, 65))
BEDDING: tuple[Color, ...] = ((200, 80, 70), (70, 110, 170), (230, 210, 150), (120, 160, 120), (160, 120, 170))
POTS: tuple[Color, ...] = ((170, 85, 50), (200, 200, 195), (60, 60, 70), (150, 120, 90))
LEAVES: tuple[Color, ...] = ((50, 120, 50), (70, 140, 60), (35, 95, 45), (90, 150, 70))
WHITE = np.array((235.0, 235.0, 232.0))
CERAMIC = np.array((245.0, 245.0, 242.0))
METAL: Color = (170, 172, 175)
DARK: Color = (25, 25, 28)
SCREEN_GLOW: Color = (40, 60, 90)
STONE: tuple[Color, ...] = ((60, 60, 62), (200, 195, 185), (120, 110, 100))
BOOKS: tuple[Color, ...] = ((160, 40, 40), (40, 70, 140), (200, 170, 60), (50, 120, 70), (220, 220, 210), (90, 50, 110))

LEG = 0.045  # square leg side, metres
PANEL = 0.025  # shelf / wardrobe board thickness


def _pick(rng: np.random.Generator, palette: tuple[Color, ...]) -> np.ndarray:
    base = np.array(palette[int(rng.integers(len(palette)))], dtype=np.float64)
    return np.clip(base + rng.integers(-COLOR_JITTER, COLOR_JITTER + 1, 3), 0, 255)


def _legs(p: PartList, d: float, w: float, h: float, color: np.ndarray, inset: float = 0.03, side: float = LEG) -> None:
    for sx in (-1, 1):
        for sy in (-1, 1):
            p.add(box_from_bottom(sx * (d / 2 - inset - side / 2), sy * (w / 2 - inset - side / 2), 0.0, side, side, h), color)


def chair(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    wood = _pick(rng, WOODS)
    seat_h = 0.45
    _legs(p, d, w, seat_h - 0.04, wood, inset=0.02)
    p.add(box_from_bottom(0.0, 0.0, seat_h - 0.04, d, w, 0.04), wood)
    if rng.random() < 0.5:
        p.add(box_from_bottom(0.01, 0.0, seat_h, d - 0.06, w - 0.06, 0.04), _pick(rng, FABRICS), Material.FABRIC)
    back_x = -d / 2 + 0.02
    for sy in (-1, 1):  # back posts carry the backrest
        p.add(box_from_bottom(back_x, sy * (w / 2 - 0.03), seat_h, 0.04, 0.04, h - seat_h), wood)
    rest_h = min(0.22, (h - seat_h) * 0.5)
    p.add(box_from_bottom(back_x, 0.0, h - rest_h, 0.03, w - 0.04, rest_h), wood)
    p.add(box_from_bottom(back_x, 0.0, seat_h + 0.1, 0.025, w - 0.08, 0.05), wood)
    return p


def sofa(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    fab = _pick(rng, FABRICS)
    darker = fab * 0.8
    arm_w, back_d, base_h, foot = 0.18, 0.2, 0.25, 0.08
    _legs(p, d, w, foot, _pick(rng, WOODS), inset=0.05, side=0.05)
    p.add(box_from_bottom(0.0, 0.0, foot, d, w, base_h), darker, Material.FABRIC)
    p.add(box_from_bottom(-d / 2 + back_d / 2, 0.0, foot, back_d, w, h - foot), fab, Material.FABRIC)
    for sy in (-1, 1):
        p.add(box_from_bottom(0.0, sy * (w / 2 - arm_w / 2), foot, d, arm_w, 0.62 - foot), fab, Material.FABRIC)
    n_cush = 2 if w < 1.9 else 3
    inner = w - 2 * arm_w
    cw = inner / n_cush
    seat_d = d - back_d
    for c in range(n_cush):
        y = -inner / 2 + (c + 0.5) * cw
        p.add(box_from_bottom(-d / 2 + back_d + seat_d / 2, y, foot + base_h, seat_d - 0.02, cw - 0.03, 0.14), fab * 1.08, Material.FABRIC)
        p.add(box_from_bottom(-d / 2 + back_d + 0.08, y, foot + base_h + 0.14, 0.14, cw - 0.05, h - foot - base_h - 0.2), fab * 1.12, Material.FABRIC)
    return p


def bed(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    wood = _pick(rng, WOODS)
    frame_h, mat_h, leg_h = 0.2, 0.22, 0.12
    _legs(p, d, w, leg_h, wood, inset=0.02, side=0.07)
    p.add(box_from_bottom(0.04, 0.0, leg_h, d - 0.08, w, frame_h), wood)
    p.add(box_from_bottom(0.04, 0.0, leg_h + frame_h, d - 0.12, w - 0.06, mat_h), WHITE, Material.FABRIC)
    top = leg_h + frame_h + mat_h
    p.add(box_from_bottom(-d / 2 + 0.04, 0.0, 0.0, 0.08, w, h), wood * 0.9)  # headboard
    p.add(box_from_bottom(d / 2 - 0.03, 0.0, 0.0, 0.06, w, top - 0.08), wood * 0.9)  # footboard
    blanket = _pick(rng, BEDDING)
    p.add(box_from_bottom(0.14, 0.0, top, d * 0.62, w - 0.02, 0.05), blanket, Material.FABRIC)
    n_pillows = 1 if w < 1.3 else 2
    pw = (w - 0.2) / n_pillows
    for k in range(n_pillows):
        y = -w / 2 + 0.1 + (k + 0.5) * pw
        p.add(sphere((-d / 2 + 0.32, y, top + 0.06), 1.0, scale=(0.18, pw / 2 - 0.03, 0.07)), WHITE * 0.97, Material.FABRIC)
    return p


def toilet(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    tank_d = 0.18
    bowl_r = min(w / 2 - 0.01, 0.2)
    bowl_x = -d / 2 + tank_d + bowl_r - 0.02
    p.add(frustum(bowl_x - 0.02, 0.0, 0.0, bowl_r * 0.6, bowl_r * 0.75, 0.22, 14), CERAMIC)  # pedestal
    p.add(frustum(bowl_x, 0.0, 0.22, bowl_r * 0.8, bowl_r, 0.17, 16), CERAMIC)  # bowl
    seat = _pick(rng, (WHITE, (220, 215, 200), (50, 50, 55)))
    p.add(cylinder(bowl_x + 0.01, 0.0, 0.39, bowl_r + 0.015, 0.025, 16), seat)
    if rng.random() < 0.5:  # lid up against the tank
        p.add(box_from_bottom(-d / 2 + tank_d + 0.015, 0.0, 0.415, 0.02, bowl_r * 1.8, 0.33), seat)
    p.add(box_from_bottom(-d / 2 + tank_d / 2, 0.0, 0.39, tank_d, w, h - 0.39), CERAMIC)  # tank
    p.add(box_from_bottom(-d / 2 + tank_d / 2, 0.0, h, tank_d + 0.02, w + 0.02, 0.03), CERAMIC)  # tank lid
    p.add(cylinder(-d / 2 + tank_d / 2, w / 4, h + 0.03, 0.02, 0.015, 8), METAL)  # flush button
    return p


def potted_plant(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    r = min(d, w) / 2
    pot_r, pot_h = r * 0.55, min(0.4, h * 0.3)
    p.add(frustum(0.0, 0.0, 0.0, pot_r * 0.75, pot_r, pot_h, 12), _pick(rng, POTS))
    p.add(cylinder(0.0, 0.0, pot_h - 0.02, pot_r * 0.92, 0.025, 12), (80, 60, 40))  # soil
    leaf = _pick(rng, LEAVES)
    stem_top = pot_h + (h - pot_h) * 0.45
    p.add(cylinder(0.0, 0.0, pot_h, 0.02, stem_top - pot_h, 6), (90, 70, 40))
    crown_h = h - stem_top
    if rng.random() < 0.5:  # bushy: several leaf balls
        n = int(rng.integers(4, 7))
        for k in range(n):
            a = 2 * np.pi * k / n + rng.uniform(-0.3, 0.3)
            rr = r * rng.uniform(0.35, 0.55)
            z = stem_top + crown_h * rng.uniform(0.3, 0.6)
            p.add(sphere((0.55 * r * np.cos(a) * 0.8, 0.55 * r * np.sin(a) * 0.8, z), rr), leaf * rng.uniform(0.85, 1.15))
        p.add(sphere((0.0, 0.0, h - r * 0.45), r * 0.5), leaf)
    else:  # conifer-like stacked cones
        n = 3
        for k in range(n):
            z = stem_top + k * crown_h / (n + 0.5)
            p.add(cone(0.0, 0.0, z, r * (1.0 - 0.22 * k), crown_h / n * 1.4, 10), leaf * (1.0 + 0.08 * k))
    return p


def tv_monitor(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    bezel = _pick(rng, ((20, 20, 22), (45, 45, 50), (190, 190, 195)))
    stand = _pick(rng, ((30, 30, 32), (150, 150, 155)))
    screen_h = min(w * 9 / 16, h * 0.55)
    screen_z0 = h - screen_h
    p.add(box_from_bottom(0.0, 0.0, 0.0, d, min(w * 0.5, 0.6), 0.03), stand)  # base plate
    p.add(box_from_bottom(-0.03, 0.0, 0.03, 0.06, 0.08, screen_z0 + screen_h / 2 - 0.03), stand)  # pole
    p.add(box_from_bottom(0.0, 0.0, screen_z0, 0.05, w, screen_h), bezel)  # bezel / body
    b = 0.03  # bezel rim
    p.add(box_from_bottom(0.027, 0.0, screen_z0 + b, 0.006, w - 2 * b, screen_h - 2 * b), SCREEN_GLOW, Material.SCREEN)
    return p


def table(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    wood = _pick(rng, WOODS)
    top_t = 0.04
    _legs(p, d, w, h - top_t, wood * 0.9, inset=0.05, side=0.06)
    p.add(box_from_bottom(0.0, 0.0, h - top_t, d, w, top_t), wood)
    return p


def desk(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    wood = _pick(rng, WOODS)
    top_t = 0.035
    for sy in (-1, 1):  # side panels
        p.add(box_from_bottom(0.0, sy * (w / 2 - PANEL / 2), 0.0, d, PANEL, h - top_t), wood * 0.85)
    p.add(box_from_bottom(-d / 2 + PANEL / 2, 0.0, 0.3, PANEL, w, h - top_t - 0.3), wood * 0.85)  # modesty panel
    p.add(box_from_bottom(0.0, w / 2 - 0.22, 0.0, d - 0.04, 0.4, h - top_t), wood * 0.95)  # drawer block
    for k in range(3):
        p.add(box_from_bottom(d / 2 - 0.01, w / 2 - 0.22, 0.1 + k * 0.2, 0.02, 0.1, 0.02), METAL)
    p.add(box_from_bottom(0.0, 0.0, h - top_t, d, w, top_t), wood)
    return p


def cabinet(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    body = _pick(rng, WOODS + (WHITE,))
    p.add(box_from_bottom(0.0, 0.0, 0.05, d, w, h - 0.05), body)
    p.add(box_from_bottom(0.0, 0.0, 0.0, d - 0.04, w - 0.04, 0.05), body * 0.6)  # plinth
    n_doors = 1 if w < 0.7 else 2
    for k in range(n_doors):
        y = -w / 2 + (k + 0.5) * w / n_doors
        p.add(box_from_bottom(d / 2 + 0.005, y, 0.09, 0.01, w / n_doors - 0.03, h - 0.13), body * 0.92)
        p.add(box_from_bottom(d / 2 + 0.015, y + (0.3 if k == 0 else -0.3) * w / n_doors, h * 0.6, 0.02, 0.02, 0.1), METAL)
    return p


def counter(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    body = _pick(rng, WOODS + (WHITE, (90, 110, 120)))
    top = _pick(rng, STONE)
    p.add(box_from_bottom(-0.01, 0.0, 0.0, d - 0.02, w, h - 0.04), body)
    p.add(box_from_bottom(0.0, 0.0, h - 0.04, d, w, 0.04), top)
    n = max(2, int(w / 0.6))
    for k in range(n):  # cupboard fronts with handles
        y = -w / 2 + (k + 0.5) * w / n
        p.add(box_from_bottom(d / 2 - 0.005, y, 0.1, 0.01, w / n - 0.03, h - 0.2), body * 0.9)
        p.add(box_from_bottom(d / 2 + 0.005, y, h - 0.2, 0.015, 0.12, 0.015), METAL)
    p.add(box_from_bottom(0.02, -w / 4, h - 0.005, d * 0.55, 0.45, 0.01), METAL)  # sink basin
    p.add(cylinder(-d / 2 + 0.08, -w / 4, h, 0.015, 0.2, 8), METAL)  # tap
    p.add(box_from_bottom(0.0, w / 4, h, d * 0.6, 0.55, 0.008), DARK)  # hob
    return p


def bathtub(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    rim = 0.07
    p.add(box_from_bottom(0.0, 0.0, 0.0, d, w, 0.12), CERAMIC)
    for sx in (-1, 1):
        p.add(box_from_bottom(sx * (d / 2 - rim / 2), 0.0, 0.12, rim, w, h - 0.12), CERAMIC)
    for sy in (-1, 1):
        p.add(box_from_bottom(0.0, sy * (w / 2 - rim / 2), 0.12, d - 2 * rim, rim, h - 0.12), CERAMIC)
    p.add(box_from_bottom(0.0, 0.0, 0.12, d - 2 * rim, w - 2 * rim, 0.01), (170, 200, 215))
    p.add(cylinder(-d / 2 + 0.04, -w / 2 + 0.2, h, 0.02, 0.2, 8), METAL)  # tap
    return p


def sink(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    p.add(frustum(-0.05, 0.0, 0.0, 0.09, 0.07, h - 0.15, 12), CERAMIC)  # pedestal
    p.add(box_from_bottom(0.0, 0.0, h - 0.15, d, w, 0.15), CERAMIC)  # basin
    p.add(box_from_bottom(0.02, 0.0, h - 0.002, d - 0.14, w - 0.12, 0.004), (185, 205, 215))  # basin hollow
    p.add(cylinder(-d / 2 + 0.06, 0.0, h, 0.018, 0.18, 8), METAL)
    p.add(box_from_bottom(-d / 2 + 0.06 + 0.05, 0.0, h + 0.16, 0.1, 0.025, 0.02), METAL)
    return p


def shelf(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    wood = _pick(rng, WOODS + (WHITE,))
    for sy in (-1, 1):
        p.add(box_from_bottom(0.0, sy * (w / 2 - PANEL / 2), 0.0, d, PANEL, h), wood)
    p.add(box_from_bottom(-d / 2 + 0.005, 0.0, 0.0, 0.01, w - 2 * PANEL, h), wood * 0.8)
    n = max(3, int(h / 0.38))
    gap = h / n
    for k in range(n + 1):
        z = min(k * gap, h - PANEL)
        p.add(box_from_bottom(0.0, 0.0, z, d, w - 2 * PANEL, PANEL), wood)
        if k == n:
            break
        y = -w / 2 + PANEL + 0.02
        while True:  # a row of books
            bw = rng.uniform(0.03, 0.07)
            if y + bw > w / 2 - PANEL - 0.02 or rng.random() < 0.07:
                break
            bh = min(gap - PANEL - 0.03, rng.uniform(0.18, 0.3))
            p.add(box_from_bottom(0.0, y + bw / 2, z + PANEL, d * rng.uniform(0.6, 0.85), bw, bh), _pick(rng, BOOKS))
            y += bw + 0.003
    return p


def wardrobe(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    body = _pick(rng, WOODS + (WHITE,))
    p.add(box_from_bottom(0.0, 0.0, 0.0, d, w, h), body)
    for sy in (-1, 1):
        p.add(box_from_bottom(d / 2 + 0.005, sy * w / 4, 0.05, 0.01, w / 2 - 0.03, h - 0.1), body * 0.9)
        p.add(box_from_bottom(d / 2 + 0.015, sy * 0.05, h * 0.45, 0.02, 0.02, 0.3), METAL)
    p.add(box_from_bottom(0.0, 0.0, h - 0.03, d + 0.03, w + 0.03, 0.03), body * 0.8)  # crown
    return p


def fridge(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    body = _pick(rng, ((235, 235, 235), (190, 192, 196), (40, 40, 45)))
    split = h * 0.62
    p.add(box_from_bottom(0.0, 0.0, 0.0, d, w, split - 0.01), body)
    p.add(box_from_bottom(0.0, 0.0, split, d, w, h - split), body)
    p.add(box_from_bottom(0.0, 0.0, split - 0.01, d - 0.04, w - 0.04, 0.01), DARK)  # door seam
    for z0, length in ((split - 0.45, 0.35), (split + 0.08, 0.25)):
        p.add(box_from_bottom(d / 2 + 0.02, -w / 2 + 0.06, z0, 0.03, 0.025, length), METAL)
    return p


def lamp(rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    d, w, h = size
    p = PartList()
    metal = _pick(rng, ((40, 40, 40), (180, 150, 90), (170, 172, 175)))
    p.add(cylinder(0.0, 0.0, 0.0, min(d, w) * 0.4, 0.03, 12), metal)
    p.add(cylinder(0.0, 0.0, 0.03, 0.015, h - 0.3, 6), metal)
    shade = _pick(rng, ((240, 230, 200), (220, 220, 215), (200, 170, 130)))
    p.add(frustum(0.0, 0.0, h - 0.32, min(d, w) / 2, min(d, w) * 0.3, 0.32, 12), shade, Material.FABRIC)
    return p


BUILDERS: dict[str, Callable[[np.random.Generator, tuple[float, float, float]], PartList]] = {
    "chair": chair, "sofa": sofa, "bed": bed, "toilet": toilet, "potted_plant": potted_plant,
    "tv_monitor": tv_monitor, "table": table, "desk": desk, "cabinet": cabinet, "counter": counter,
    "bathtub": bathtub, "sink": sink, "shelf": shelf, "wardrobe": wardrobe, "fridge": fridge, "lamp": lamp,
}


def build_model(model: str, rng: np.random.Generator, size: tuple[float, float, float]) -> PartList:
    """Build the named model; raises ValueError for an unknown model name."""
    if model not in BUILDERS:
        raise ValueError(f"unknown furniture model {model!r}; expected one of {sorted(BUILDERS)}")
    return BUILDERS[model](rng, size)
