"""Numbered arrows on the agent's view (VLMNav's projection, paper Fig. 2 / App. C.1).

Each candidate becomes a red line from the agent's foot point to its projected landing
point, ending in a white disc with a red rim and the candidate's number in black;
action 0 is a disc at the left edge labelled "TURN AROUND". Sizes scale with the
image height (VLMNav scales with height / 1080) so the numbers stay legible from
240x135 up to the authors' 1920x1080. The chosen action can be
highlighted (green disc, as VLMNav does). For Instance-Image-Goal the paper's prompt
shows the current view and the goal image side by side: :func:`compose_iin`.

Geometry: the candidate's landing point is projected with the simulator's camera
(:class:`~compassnav.sim.types.Camera`, pitch included); arrows start at the bottom
centre (the foot lies below the image) and end exactly at that projection. A landing
point nearer than the nearest visible floor (~0.35 m ahead for the authors' 1.5 m
camera pitched 0.45 rad down, ~1.4 m for habitat's level 0.88 m one) is drawn where its
ray enters the image at the bottom row. The numbered disc sits on the tip, moved inward
only where it would be cut by the border; :func:`project_candidates` gives both pixels
(``compassnav decide --json`` reports the disc's as ``pixel``).

Shapes are drawn with OpenCV (fast, anti-aliased); the digits and labels are rendered
once per size with Pillow in DejaVu Sans Bold (fonts-dejavu-core) or Pillow's default
font, cached as alpha masks and blended in, so a 640x480 frame takes well under 3 ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from compassnav.decision.actions import TURN_AROUND_ID, Candidate, PolarAction
from compassnav.decision.geometry import ray_lines
from compassnav.sim.types import Camera, Pose

RED = (255, 0, 0)
WHITE = (255, 255, 255)
BLACK = (0, 0, 0)
GREEN = (0, 200, 0)
ESCAPE_PROBE_ID = -1  # id of the stand-in candidate used to project an escape move
_MIN_FORWARD_M = 1e-6
"""A landing point must lie this far in front of the camera (along its axis) to be drawn."""

_FONT_PATHS = (
    "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf",
    "/usr/share/fonts/TTF/DejaVuSans-Bold.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans-Bold.ttf",
    "DejaVuSans-Bold.ttf",
)


@lru_cache(maxsize=64)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    for path in _FONT_PATHS:
        if path.startswith("/") and not Path(path).is_file():
            continue
        try:
            return ImageFont.truetype(path, size)
        except OSError:
            continue
    return ImageFont.load_default(size=size)


@lru_cache(maxsize=512)
def _glyphs(text: str, size: int) -> np.ndarray:
    """(h, w) float32 alpha mask of ``text`` rendered at ``size`` px, tightly cropped."""
    font = _font(size)
    left, top, right, bottom = font.getbbox(text)
    w, h = max(1, right - left), max(1, bottom - top)
    canvas = Image.new("L", (w + 2, h + 2), 0)
    ImageDraw.Draw(canvas).text((1 - left, 1 - top), text, fill=255, font=font)
    mask = np.asarray(canvas, dtype=np.float32) / 255.0
    mask.setflags(write=False)
    return mask


def draw_text(img: np.ndarray, text: str, center: tuple[float, float], size: int, color=BLACK, anchor: str = "center") -> None:
    """Blend ``text`` into ``img`` (in place); ``anchor`` is "center" or "left" (x = left edge)."""
    mask = _glyphs(text, max(4, int(size)))
    h, w = mask.shape
    x0 = int(round(center[0] - (w / 2 if anchor == "center" else 0)))
    y0 = int(round(center[1] - h / 2))
    H, W = img.shape[:2]
    xs, ys = max(0, x0), max(0, y0)
    xe, ye = min(W, x0 + w), min(H, y0 + h)
    if xe <= xs or ye <= ys:
        return
    a = mask[ys - y0 : ye - y0, xs - x0 : xe - x0, None]
    patch = img[ys:ye, xs:xe].astype(np.float32)
    img[ys:ye, xs:xe] = (patch * (1.0 - a) + np.asarray(color, dtype=np.float32) * a + 0.5).astype(np.uint8)


@dataclass(frozen=True)
class OverlayStyle:
    """Sizes as fractions of the image height (VLMNav scales with height / 1080)."""

    line_width: float = 0.009  # 4 px at 480, 2 px at 240
    circle_radius: float = 0.045  # 22 px at 480, 11 px at 240
    rim_width: float = 0.005
    font_scale: float = 1.25  # digit height relative to the circle radius
    label_scale: float = 0.9  # "TURN AROUND" text height relative to the circle radius
    edge_margin: float = 0.02  # keep discs this far (fraction of height) inside the image

    def sizes(self, height: int) -> tuple[int, int, int, int, int]:
        lw = max(2, int(round(self.line_width * height)))
        rad = max(10, int(round(self.circle_radius * height)))
        rim = max(1, int(round(self.rim_width * height)))
        font = max(8, int(round(self.font_scale * rad)))
        label = max(10, int(round(self.label_scale * rad)))
        return lw, rad, rim, font, label


@dataclass(frozen=True)
class ArrowPixels:
    """Where one candidate is drawn: the arrow's ``tip`` (the landing point's projection)
    and its numbered disc's centre ``label`` (the tip, moved inside just enough that the
    disc is never cut by the border)."""

    tip: tuple[int, int]
    label: tuple[int, int]


def landing_pixel(action: PolarAction, camera: Camera) -> tuple[float, float] | None:
    """Continuous pixel (u, v) of a polar action's landing point ``(r cos theta, r sin
    theta, 0)`` in the agent frame; a point nearer than the nearest visible floor (below
    the image) is moved up its ray's image line to the bottom row, which keeps the arrow
    pointing the way the agent turns. None if it lies behind the camera."""
    point = np.array([[action.r * math.cos(action.theta), action.r * math.sin(action.theta), 0.0]])
    uv, z = camera.project(point)
    if not z[0] > _MIN_FORWARD_M:
        return None
    u, v = float(uv[0, 0]), float(uv[0, 1])
    bottom = camera.image_height - 1.0
    if v > bottom:
        u_v, c = ray_lines(camera, np.array([action.theta]))
        u, v = float(u_v[0] + (bottom - camera.horizon_v) * c[0]), bottom
    return u, v


def project_candidates(
    candidates: list[Candidate], camera: Camera, style: OverlayStyle | None = None
) -> dict[int, ArrowPixels]:
    """Image pixels of each non-turn-around candidate's arrow tip and numbered disc."""
    st = style or OverlayStyle()
    k = camera.intrinsics
    _, rad, rim, _, _ = st.sizes(k.height)
    pad = rad + rim + int(round(st.edge_margin * k.height))
    out: dict[int, ArrowPixels] = {}
    for c in candidates:
        if c.id == TURN_AROUND_ID:
            continue
        uv = landing_pixel(c.action, camera)
        if uv is None:
            continue  # behind or beside the camera: not drawable
        tip = (int(round(uv[0])), int(round(uv[1])))
        label = (min(max(tip[0], pad), k.width - 1 - pad), min(max(tip[1], pad), k.height - 1 - pad))
        out[c.id] = ArrowPixels(tip, label)
    return out


def arrow_foot(width: int, height: int) -> tuple[int, int]:
    """Where every arrow starts: the bottom centre (VLMNav draws from the agent's foot)."""
    return width // 2, height - 1


def turn_around_anchor(width: int, height: int, style: OverlayStyle | None = None) -> tuple[int, int]:
    """Centre of the id-0 disc: at the left edge, half-way down (VLMNav: x = 5% of W)."""
    st = style or OverlayStyle()
    _, rad, rim, _, _ = st.sizes(height)
    return (max(int(math.ceil(0.05 * width)), rad + rim + 1), height // 2)


def _disc(img: np.ndarray, center: tuple[int, int], rad: int, rim: int, text: str, font: int, chosen: bool) -> None:
    cv2.circle(img, center, rad, GREEN if chosen else WHITE, -1, lineType=cv2.LINE_AA)
    cv2.circle(img, center, rad, RED, rim, lineType=cv2.LINE_AA)
    draw_text(img, text, center, font if len(text) == 1 else int(font * 0.8), BLACK)


def draw_candidates(
    rgb: np.ndarray,
    candidates: list[Candidate],
    camera: Camera,
    chosen_id: int | None = None,
    style: OverlayStyle | None = None,
) -> np.ndarray:
    """A copy of ``rgb`` with the candidates' arrows, numbered discs and TURN AROUND."""
    st = style or OverlayStyle()
    img = np.array(rgb, dtype=np.uint8, copy=True, order="C")
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"rgb must be (H, W, 3), got shape {img.shape}")
    if img.shape[:2] != (camera.image_height, camera.width):
        raise ValueError(f"rgb shape {img.shape[:2]} does not match the camera's {camera.image_height}x{camera.width} image")
    h, w = img.shape[:2]
    lw, rad, rim, font, label = st.sizes(h)
    pixels = project_candidates(candidates, camera, st)
    foot = arrow_foot(w, h)
    for cid, px in pixels.items():
        cv2.line(img, foot, px.tip, RED, lw + (1 if cid == chosen_id else 0), lineType=cv2.LINE_AA)
    for cid, px in pixels.items():
        _disc(img, px.label, rad, rim, str(cid), font, cid == chosen_id)
    if any(c.id == TURN_AROUND_ID for c in candidates):
        anchor = turn_around_anchor(w, h, st)
        _disc(img, anchor, rad, rim, "0", font, chosen_id == TURN_AROUND_ID)
        draw_text(img, "TURN AROUND", (2, anchor[1] + rad + rim + label * 0.8), label, RED, anchor="left")
    return img


IIN_BORDER_FRACTION = 0.02
"""White border of the IIN composite, as a fraction of the view height (about 2%)."""


def iin_border(height: int) -> int:
    """Border in pixels of :func:`compose_iin` for a view ``height`` pixels high: the view
    sits at ``(border, border)`` in the composite."""
    return max(2, int(round(IIN_BORDER_FRACTION * height)))


def compose_iin(view: np.ndarray, goal_image: np.ndarray, border: int | None = None, label: str = "GOAL IMAGE") -> np.ndarray:
    """Current view (left) and goal image (right) on white, the goal labelled GOAL IMAGE.

    The goal image is resized to the view's height (aspect kept); the white border is
    about 2% of the height between and around the two images.
    """
    v = np.asarray(view, dtype=np.uint8)
    g = np.asarray(goal_image, dtype=np.uint8)
    if v.ndim != 3 or g.ndim != 3 or v.shape[2] != 3 or g.shape[2] != 3:
        raise ValueError(f"view and goal image must be (H, W, 3), got {v.shape} and {g.shape}")
    h = v.shape[0]
    if g.shape[0] != h:
        gw = max(1, int(round(g.shape[1] * h / g.shape[0])))
        g = cv2.resize(g, (gw, h), interpolation=cv2.INTER_AREA)
    b = iin_border(h) if border is None else int(border)
    canvas = np.full((h + 2 * b, v.shape[1] + g.shape[1] + 3 * b, 3), 255, dtype=np.uint8)
    canvas[b : b + h, b : b + v.shape[1]] = v
    x0 = 2 * b + v.shape[1]
    canvas[b : b + h, x0 : x0 + g.shape[1]] = g
    size = max(10, int(round(0.06 * h)))
    tw = _glyphs(label, size).shape[1]
    pad = max(2, size // 4)
    cx = x0 + g.shape[1] // 2
    cv2.rectangle(canvas, (cx - tw // 2 - pad, b), (cx + tw // 2 + pad, b + size + 2 * pad), WHITE, -1)
    draw_text(canvas, label, (cx, b + pad + size / 2), size, BLACK)
    return canvas


def escape_caption(r: float, theta: float) -> str:
    """The caption of an escape move (a move that is none of the arrows): distance and turn."""
    deg = math.degrees(theta)
    turn = "straight" if abs(deg) < 0.5 else f"{'left' if deg > 0 else 'right'} {abs(deg):.0f} deg"
    return f"ESCAPE: {r:.2f} m, {turn}"


def draw_escape(
    img: np.ndarray, action: PolarAction, pose: Pose, camera: Camera, style: OverlayStyle | None = None,
) -> None:
    """Mark an escape move on an overlay image (in place): the caption at the top and, when
    the move's heading is inside the field of view, a green arrow towards its landing point.
    The candidates stay drawn, none highlighted: the agent took none of them."""
    st = style or OverlayStyle()
    lw, _, _, _, label = st.sizes(img.shape[0])
    if abs(action.theta) < camera.intrinsics.hfov / 2:
        probe = Candidate(ESCAPE_PROBE_ID, action, action.landing(pose), False)
        px = project_candidates([probe], camera, st).get(ESCAPE_PROBE_ID)
        if px is not None:
            foot = arrow_foot(img.shape[1], img.shape[0])
            cv2.arrowedLine(img, foot, px.tip, GREEN, lw + 1, line_type=cv2.LINE_AA)
    draw_text(img, escape_caption(action.r, action.theta), (img.shape[1] / 2, label), label, GREEN)
