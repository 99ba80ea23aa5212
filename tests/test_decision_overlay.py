"""Overlay: arrows and discs land where the landing points project; IIN composite."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.decision import Candidate, PolarAction, propose, turn_around_candidate
from compassnav.decision.config import ActionProposalConfig
from compassnav.decision.overlay import (
    GREEN,
    RED,
    OverlayStyle,
    compose_iin,
    draw_candidates,
    project_candidates,
    turn_around_anchor,
)
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

H_CAM = 0.88


def scene(w, h):
    k = CameraIntrinsics(w, h, math.radians(79.0))
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[..., 2] = 120  # blue background: no red anywhere before drawing
    return k, rgb


def is_red(px):
    return px[..., 0] > 200 and px[..., 1] < 60 and px[..., 2] < 60


@pytest.mark.parametrize("w, h", [(640, 480), (320, 240)])
def test_discs_and_arrows_at_projected_points(w, h):
    k, rgb = scene(w, h)
    pose = Pose(0, 0, 0)
    far = PolarAction(3.0, 0.25)  # a far landing point projects inside the image unclamped
    c = [turn_around_candidate(pose), Candidate(1, far, far.landing(pose), False),
         Candidate(2, PolarAction(1.7, -0.3), PolarAction(1.7, -0.3).landing(pose), True)]
    tips = {cid: px.label for cid, px in project_candidates(c, Camera(k, H_CAM)).items()}
    u = k.cx - k.fx * math.tan(0.25)
    v = k.cy + k.fy * H_CAM / (3.0 * math.cos(0.25))
    assert tips[1] == (round(u), round(v))
    img = draw_candidates(rgb, c, Camera(k, H_CAM))
    _, rad, rim, _, _ = OverlayStyle().sizes(h)
    for _cid, (tu, tv) in tips.items():
        assert (img[tv, tu - rad // 2:tu + rad // 2] > 200).all(axis=-1).any()  # white disc (number in black)
        assert is_red(img[tv, tu + rad])  # red rim
        # the arrow: red pixels on the segment from the foot to the tip, just outside the disc
        t = 1.0 - (rad + rim + 3) / math.hypot(tu - w // 2, tv - (h - 1))
        pu, pv = round(w // 2 + t * (tu - w // 2)), round(h - 1 + t * (tv - (h - 1)))
        patch = img[max(pv - 2, 0):pv + 3, max(pu - 2, 0):pu + 3]
        assert (patch[..., 0] > 200).any()
    # id 0 at the left edge with its label in red beneath
    ax, ay = turn_around_anchor(w, h)
    assert ax < 0.1 * w and is_red(img[ay, ax + rad])
    below = img[ay + rad + rim:ay + rad + rim + 3 * rad, 0:w // 3]
    assert (below[..., 0] > 200).sum() > 20
    # the input is not modified
    assert not (rgb[..., 0] > 0).any()


def test_highlight_chosen():
    k, rgb = scene(640, 480)
    pose = Pose(0, 0, 0)
    c = propose(np.zeros((480, 640), np.float32), Camera(k, H_CAM), pose, config=ActionProposalConfig(fallback_arrows=False))  # only id 0
    img = draw_candidates(rgb, c, Camera(k, H_CAM), chosen_id=0)
    ax, ay = turn_around_anchor(640, 480)
    _, rad, _, _, _ = OverlayStyle().sizes(480)
    px = img[ay - rad // 2, ax]
    assert tuple(px) == GREEN
    assert tuple(RED) != tuple(px)


def test_bad_shapes_raise():
    k, rgb = scene(640, 480)
    with pytest.raises(ValueError):
        draw_candidates(rgb[:10], [], Camera(k, H_CAM))


def test_iin_composite():
    k, rgb = scene(320, 240)
    goal = np.full((480, 640, 3), 50, np.uint8)
    out = compose_iin(rgb, goal)
    b = max(2, round(0.02 * 240))
    assert out.shape == (240 + 2 * b, 320 + 320 + 3 * b, 3)
    assert (out[:b] == 255).all() and (out[:, 320 + b:320 + 2 * b] == 255).all()
    assert (out[b + 120, b + 10] == rgb[120, 10]).all()
    right = out[b:b + 240, 2 * b + 320:2 * b + 640]
    assert (right[-5:] == 50).all()  # the goal image
    assert (right[:30] < 30).any()  # black "GOAL IMAGE" text at the top
