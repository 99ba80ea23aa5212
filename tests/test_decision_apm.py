"""APM and explored map on analytic depth: a flat floor and walls by ray-plane intersection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.decision import (
    TURN_AROUND_ID,
    ActionProposalConfig,
    ExploredMap,
    PolarAction,
    cast_rays,
    propose,
)
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

H_CAM = 0.88


def intr(w: int = 640, h: int = 480) -> CameraIntrinsics:
    return CameraIntrinsics(w, h, math.radians(79.0))


def analytic_depth(k: CameraIntrinsics, walls: list[tuple[float, float, float]] = (), h: float = H_CAM) -> np.ndarray:
    """z-depth of an infinite floor plus vertical walls n . (x_fwd, y_left) = c.

    Each wall is (nx, ny, c) in the camera's ground frame (forward, left). Pixel ray
    direction in camera coords: forward 1, left (cx - u)/fx, down (v - cy)/fy.
    """
    u = np.arange(k.width) + 0.5
    v = np.arange(k.height) + 0.5
    uu, vv = np.meshgrid(u, v)
    left = (k.cx - uu) / k.fx
    down = (vv - k.cy) / k.fy
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(down > 0, h / down, np.inf)
        for nx, ny, c in walls:
            denom = nx * 1.0 + ny * left
            t = np.where(denom > 1e-12, c / denom, np.inf)
            z = np.minimum(z, np.where(t > 0, t, np.inf))
    z[~np.isfinite(z)] = 0.0  # no return (the sky of an infinite floor)
    return z.astype(np.float32)


CFG = ActionProposalConfig()
LINE = ActionProposalConfig(agent_radius=0.0)  # VLMNav's line rays, for exact ray geometry
NO_FALLBACK = ActionProposalConfig(fallback_arrows=False)  # what the APM itself finds, no default arrows
R = CFG.clearance  # the default agent's radius: the config derives it from the simulator


def test_open_floor_gives_r_max_everywhere():
    k = intr()
    c = propose(analytic_depth(k), Camera(k, H_CAM), Pose(0, 0, 0))
    assert c[0].id == TURN_AROUND_ID and c[0].action == PolarAction(0.0, math.pi)
    assert len(c) >= 4
    assert all(x.r == pytest.approx(CFG.r_max) for x in c[1:])


@pytest.mark.parametrize("dist", [1.6, 2.0, 2.3])
def test_wall_ahead_clips_radius(dist):
    """Wall perpendicular at `dist`: line ray theta reaches it at dist / cos(theta)."""
    k = intr()
    c = propose(analytic_depth(k, [(1.0, 0.0, dist)]), Camera(k, H_CAM), Pose(0, 0, 0), config=LINE)
    assert len(c) > 1
    for x in c[1:]:
        expected = min(LINE.clip_factor * dist / math.cos(x.theta), LINE.r_max)
        # The last floor pixel before the wall is within one pixel row of the wall's base.
        assert x.r == pytest.approx(expected, rel=0.02)
        assert x.r <= dist - 0.2


@pytest.mark.parametrize("dist", [1.8, 2.3, 2.8])
def test_wall_ahead_with_agent_width(dist):
    """The agent's disc touches a perpendicular wall when its centre is R from it:
    along ray theta that is (dist - R) / cos(theta)."""
    k = intr()
    c = propose(analytic_depth(k, [(1.0, 0.0, dist)]), Camera(k, H_CAM), Pose(0, 0, 0))
    assert len(c) > 1
    for x in c[1:]:
        expected = min(CFG.clip_factor * (dist - R) / math.cos(x.theta), CFG.r_max)
        assert x.r == pytest.approx(expected, rel=0.03)


def test_ray_ranges_match_geometry():
    k = intr()
    rays = cast_rays(analytic_depth(k, [(1.0, 0.0, 3.0)]), Camera(k, H_CAM), LINE)
    assert np.all(np.abs(rays.thetas) < k.hfov / 2)
    np.testing.assert_allclose(rays.ranges, 3.0 / np.cos(rays.thetas), rtol=0.02)


def test_facing_wall_only_turn_around():
    k = intr()
    c = propose(analytic_depth(k, [(1.0, 0.0, 0.6)]), Camera(k, H_CAM), Pose(0, 0, 0), config=NO_FALLBACK)
    assert [x.id for x in c] == [TURN_AROUND_ID]


def test_short_free_space_dropped_below_r_min():
    """Wall at 1.05 m: its base is floor-height within tolerance only for the lowest rows
    (r ~ 1.05, clipped 0.70 < r_min) -> dropped."""
    k = intr()
    c = propose(analytic_depth(k, [(1.0, 0.0, 1.05)]), Camera(k, H_CAM), Pose(0, 0, 0), config=NO_FALLBACK)
    assert all(x.r >= CFG.r_min for x in c[1:])
    assert [x.id for x in c] == [TURN_AROUND_ID]


def test_side_wall_only_on_one_side():
    """A wall 1.2 m to the left running forward: left rays hit it, right rays are open."""
    k = intr()
    depth = analytic_depth(k, [(0.0, 1.0, 1.2)])
    c = propose(depth, Camera(k, H_CAM), Pose(0, 0, 0), config=LINE)
    for x in c[1:]:
        if x.theta > 0:
            assert x.r == pytest.approx(min(LINE.clip_factor * 1.2 / math.sin(x.theta), LINE.r_max), rel=0.03)
        else:
            assert x.r == pytest.approx(LINE.r_max)
    # with the agent's width, a left ray stops when the disc's edge reaches the wall
    for x in propose(depth, Camera(k, H_CAM), Pose(0, 0, 0))[1:]:
        if x.theta > 0.3:
            assert x.r == pytest.approx(min(CFG.clip_factor * (1.2 - R) / math.sin(x.theta), CFG.r_max), rel=0.05)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 0.0, -1.0])
def test_bad_depth_no_exception(bad):
    k = intr()
    d = analytic_depth(k)
    rng = np.random.default_rng(0)
    mask = rng.random(d.shape) < 0.3
    d[mask] = bad
    c = propose(d, Camera(k, H_CAM), Pose(1.0, 2.0, 0.5))
    assert c[0].id == 0
    allbad = np.full_like(d, bad)
    only_turn = ActionProposalConfig(fallback_arrows=False)
    assert [x.id for x in propose(allbad, Camera(k, H_CAM), Pose(0, 0, 0), config=only_turn)] == [0]
    # the authors' rule (default): with nothing navigable, the four default arrows
    fallback = propose(allbad, Camera(k, H_CAM), Pose(0, 0, 0))
    half = k.hfov / 2
    assert [x.id for x in fallback] == [0, 1, 2, 3, 4]
    np.testing.assert_allclose([x.theta for x in fallback[1:]],
                               [0.7 * half, math.radians(11.5), -math.radians(11.5), -0.7 * half])
    assert all(x.r == 1.5 for x in fallback[1:])


def test_bad_shape_raises():
    k = intr()
    with pytest.raises(ValueError):
        propose(np.zeros((10, 10), np.float32), Camera(k, H_CAM), Pose(0, 0, 0))


def test_ids_contiguous_left_to_right_and_spacing():
    k = intr()
    delta, big = CFG.spacing(k.hfov)
    # VLMNav's rule: min_angle = HFOV in degrees / 360, read as radians
    assert (delta, big) == pytest.approx((0.9 * math.degrees(k.hfov) / 360, 4 * math.degrees(k.hfov) / 360))
    rng = np.random.default_rng(1)
    for trial in range(30):
        walls = [(math.cos(a), math.sin(a), c) for a, c in zip(rng.uniform(-1.2, 1.2, 3), rng.uniform(1.3, 4.0, 3), strict=True)]
        emap = ExploredMap.around(Pose(0, 0, 0), size_m=12)
        if trial % 2:
            emap.explored[:, : emap.explored.shape[1] // 2 + 80] = True  # explore x < 0.8 m
        pose = Pose(0.0, 0.0, 0.0)
        c = propose(analytic_depth(k, walls), Camera(k, H_CAM), pose, emap)
        assert [x.id for x in c] == list(range(len(c)))
        thetas = [x.theta for x in c[1:]]
        assert thetas == sorted(thetas, reverse=True)  # left (theta > 0) first
        for i, a in enumerate(c[1:]):
            assert CFG.r_min <= a.r <= CFG.r_max
            np.testing.assert_allclose(a.landing, a.action.landing(pose))
            for b in c[1 + i + 1 :]:
                gap = abs(a.theta - b.theta)
                assert gap >= delta - 1e-9
                if a.explored or b.explored:
                    # an explored action keeps theta_Delta from every other chosen action
                    assert gap >= big - 1e-9


def test_explored_actions_use_larger_spacing():
    k = intr()
    depth = analytic_depth(k, [(1.0, 0.0, 4.0)])  # probes at 0.8 r stay on the 12 m map
    pose = Pose(0, 0, 0)
    unexplored = propose(depth, Camera(k, H_CAM), pose, ExploredMap.around(pose, 12))
    full = ExploredMap.around(pose, 12)
    full.explored[:] = True
    explored = propose(depth, Camera(k, H_CAM), pose, full)
    assert all(not x.explored for x in unexplored[1:])
    assert all(x.explored for x in explored[1:])
    assert len(explored) < len(unexplored)  # theta_Delta (50 deg) fits fewer actions in 79 deg
    assert len(explored) >= 2


def test_explored_map_marks_fan_within_two_metres():
    k = intr()
    pose = Pose(1.0, -2.0, math.pi / 2)  # facing +y
    emap = ExploredMap.around(pose, size_m=10)
    emap.update(analytic_depth(k), Camera(k, H_CAM), pose)
    assert emap.is_explored([[1.0, -2.0 + 1.9]])[0]  # straight ahead, 1.9 m
    assert emap.is_explored([[1.0, -2.0 + 0.5]])[0]  # under the camera's blind zone
    assert not emap.is_explored([[1.0, -2.0 + 2.2]])[0]  # beyond 2 m
    assert not emap.is_explored([[1.0, -2.0 - 1.0]])[0]  # behind
    assert not emap.is_explored([[1.0 + 1.5, -2.0 + 0.5]])[0]  # right, outside the FOV
    assert not emap.is_explored([[100.0, 100.0]])[0]  # off the map
    # area of a 2 m sector of the FOV: hfov/2 * r^2
    assert emap.explored_area == pytest.approx(k.hfov / 2 * 4.0, rel=0.06)
    img = emap.to_image(pose)
    assert img.shape == emap.explored.shape + (3,) and img.dtype == np.uint8


def test_explored_map_wall_limits_fan():
    k = intr()
    pose = Pose(0, 0, 0)
    emap = ExploredMap.around(pose, size_m=10)
    emap.update(analytic_depth(k, [(1.0, 0.0, 1.5)]), Camera(k, H_CAM), pose)
    assert emap.is_explored([[1.4, 0.0]])[0]
    assert not emap.is_explored([[1.7, 0.0]])[0]


def test_low_resolution_works():
    k = intr(160, 120)
    c = propose(analytic_depth(k, [(1.0, 0.0, 2.0)]), Camera(k, H_CAM), Pose(0, 0, 0))
    assert len(c) > 1
    for x in c[1:]:
        assert x.r == pytest.approx(min(CFG.clip_factor * (2.0 - R) / math.cos(x.theta), CFG.r_max), rel=0.05)


def test_config_rejects_contradicting_spacings_and_radii():
    """The paper requires theta_Delta > theta_delta; r_min > r_max would drop every action."""
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="theta_Delta"):
        ActionProposalConfig(theta_delta=0.4, theta_Delta=0.2)
    with pytest.raises(ValidationError, match="theta_Delta"):
        ActionProposalConfig(theta_delta=0.4, theta_Delta=0.4)
    with pytest.raises(ValidationError, match="explore_bias"):
        ActionProposalConfig(explore_bias=0.5)
    with pytest.raises(ValidationError, match="r_min"):
        ActionProposalConfig(r_min=CFG.r_max + 0.1)
    assert ActionProposalConfig(r_min=CFG.r_max).r_min == CFG.r_max


@pytest.mark.parametrize("dist", [1.5, 2.0, 4.0])
def test_clip_then_drop_below_r_min(dist):
    """Paper order: r <- min(2/3 r, r_max), then drop r < r_min. With r_min = r_max only
    actions whose clipped radius reaches r_max survive, each exactly r_max long."""
    k = intr()
    cfg = ActionProposalConfig(agent_radius=0.0, r_min=LINE.r_max, fallback_arrows=False)
    depth = analytic_depth(k, [(1.0, 0.0, dist)])
    got = propose(depth, Camera(k, H_CAM), Pose(0, 0, 0), config=cfg)
    rays = cast_rays(depth, Camera(k, H_CAM), cfg)
    reach = np.minimum(cfg.clip_factor * rays.ranges, cfg.r_max) >= cfg.r_min
    assert (len(got) > 1) == bool(reach.any())
    assert all(x.r == pytest.approx(cfg.r_max) for x in got[1:])
