"""The decision layer with the authors' pitched camera (1.5 m, -0.45 rad, HFOV 131 deg).

Analytic depth of a flat floor and vertical walls for any pitch; the free range of each
ray against the geometric answer; the level camera's results against the column trace
the layer used before rays were traced along image lines; arrow tips against the
landing points' projections over random poses in many houses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.decision import ActionProposalConfig, ExploredMap, cast_rays, propose
from compassnav.decision.geometry import bottom_edge_thetas, free_ranges, sanitize_depth, trace_rays
from compassnav.decision.overlay import OverlayStyle, draw_candidates, project_candidates
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

PITCH, HFOV, CAM_H = -0.45, math.radians(131.0), 1.5  # the authors' view
LINE = ActionProposalConfig(agent_radius=0.0)  # VLMNav's line rays, for exact ray geometry
CFG = ActionProposalConfig()


def authors(width: int = 480, height: int = 270) -> Camera:
    return Camera(CameraIntrinsics(width, height, HFOV), CAM_H, PITCH)


def analytic_depth(cam: Camera, walls=()) -> np.ndarray:
    """z-depth of an infinite floor plus vertical walls n . (x_fwd, y_left) = c seen by
    ``cam`` (pixel ray = forward + xc right + yc up, unit along the optical axis)."""
    xc, yc = cam.pixel_rays()
    right, up, forward = cam.axes()
    d = forward[None, :] + xc[:, None] * right[None, :] + yc[:, None] * up[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(d[:, 2] < 0, -cam.height / d[:, 2], np.inf)
        for nx, ny, c in walls:
            denom = nx * d[:, 0] + ny * d[:, 1]
            t = np.where(denom > 1e-12, c / denom, np.inf)
            z = np.minimum(z, np.where(t > 0, t, np.inf))
    z[~np.isfinite(z)] = 0.0
    return z.reshape(cam.image_height, cam.width).astype(np.float32)


def test_trace_samples_lie_on_the_projected_floor_ray():
    cam = authors()
    thetas = np.linspace(-1.2, 1.2, 9)
    tr = trace_rays(cam, thetas)
    for j, th in enumerate(thetas):
        n = tr.count[j]
        assert n > 10
        s = np.linspace(0.4, 30.0, 400)
        uv, z = cam.project(np.stack([s * math.cos(th), s * math.sin(th), 0 * s], axis=1))
        seen = (z > 0) & (uv[:, 1] < cam.image_height) & (uv[:, 1] >= 0) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width)
        # every sample pixel's centre lies within one pixel of the ray's projected line
        (u0, v0), (u1, v1) = uv[seen][0], uv[seen][-1]
        pu, pv = tr.cols[:n, j] + 0.5, tr.rows[:n, j] + 0.5
        dist = np.abs((u1 - u0) * (pv - v0) - (v1 - v0) * (pu - u0)) / math.hypot(u1 - u0, v1 - v0)
        assert dist.max() <= 1.0
        assert tr.rows[0, j] == cam.image_height - 1  # starts at the bottom edge


def view_exit(cam: Camera, theta: float, margin: float, far: float = 1e3) -> float:
    """Floor distance along ray ``theta`` at which it leaves the image's side margins
    (the furthest floor a trace can see), by bisection on the projection; ``far`` if
    it never does before the horizon."""
    def inside(s: float) -> bool:
        uv, z = cam.project(np.array([[s * math.cos(theta), s * math.sin(theta), 0.0]]))
        return bool(z[0] > 0 and margin <= uv[0, 0] < cam.width - margin)

    if inside(far):
        return far
    lo, hi = 0.05, far
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if inside(mid) else (lo, mid)
    return lo


def view_entry(cam: Camera, theta: float) -> float:
    """Floor distance along ray ``theta`` at which it enters the image at the bottom edge."""
    lo, hi = 0.0, 50.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        uv, z = cam.project(np.array([[mid * math.cos(theta), mid * math.sin(theta), 0.0]]))
        lo, hi = (lo, mid) if (z[0] > 0 and uv[0, 1] <= cam.image_height) else (mid, hi)
    return hi


PIXEL_SLACK = 2.0
"""A trace ends on the last whole sample pixel in view: up to one step (1 px) plus the
pixel's rounding (1 px) inside the margin."""


def geometric_bounds(cam: Camera, theta: float, wall: float, margin: float) -> tuple[float, float]:
    """The free range a line ray must have, known to the pixel: where it meets the wall
    ``wall`` m along it (inf = none) or leaves the view at the side margin, whichever is
    nearer (between the exits at the margin and ``PIXEL_SLACK`` px inside it). If the wall
    stands nearer than the nearest floor the ray shows, its first sample sees the wall:
    0, or the wall itself where that sample sees the wall's foot (within the height
    tolerance of the floor, VLMNav's navigability rule): (0, wall)."""
    if wall < view_entry(cam, theta):
        return 0.0, wall
    return min(wall, view_exit(cam, theta, margin + PIXEL_SLACK)), min(wall, view_exit(cam, theta, margin))


def assert_geometric(cam: Camera, thetas: np.ndarray, ranges: np.ndarray, wall, rtol: float = 0.02) -> None:
    """Each line ray's free range is the geometric one (:func:`geometric_bounds`); rays that
    reach the horizon in view are longer than 20 m."""
    margin = LINE.edge_margin * cam.width
    for t, r in zip(thetas, ranges, strict=True):
        lo, hi = geometric_bounds(cam, float(t), wall(float(t)), margin)
        if lo > 100.0:
            assert r > 20.0, (t, r)
        elif lo == 0.0:
            assert r == 0.0 or r == pytest.approx(hi, rel=rtol), (t, r, hi)
        else:
            assert lo * (1 - rtol) <= r <= hi * (1 + rtol), (t, r, lo, hi)


def test_empty_floor_free_range_equals_geometry():
    """No walls: a ray is floor until it leaves the view at the side, or (central rays)
    up to the horizon, far beyond r_max / clip_factor; every action is r_max long."""
    cam = authors()
    rays = cast_rays(analytic_depth(cam), cam, LINE)
    assert len(rays.thetas) >= 20
    exits = np.array([view_exit(cam, float(t), LINE.edge_margin * cam.width) for t in rays.thetas])
    assert (exits < 100.0).any() and (exits > 100.0).any()  # both kinds of ray occur
    assert_geometric(cam, rays.thetas, rays.ranges, lambda t: math.inf)
    c = propose(analytic_depth(cam), cam, Pose(0, 0, 0), config=LINE)
    assert len(c) >= 4 and all(x.r == pytest.approx(LINE.r_max) for x in c[1:] if abs(x.theta) < 0.8)


@pytest.mark.parametrize("dist", [1.0, 1.8, 3.0])
@pytest.mark.parametrize("size", [(480, 270), (240, 135)])
def test_wall_ahead_free_range_equals_geometry(dist, size):
    """Empty floor and a wall at ``dist``: line ray theta reaches it at dist / cos(theta)."""
    cam = authors(*size)
    rays = cast_rays(analytic_depth(cam, [(1.0, 0.0, dist)]), cam, LINE)
    assert len(rays.thetas) >= 20
    assert_geometric(cam, rays.thetas, rays.ranges, lambda t: dist / math.cos(t))


def test_side_wall_free_range_equals_geometry():
    cam = authors()
    rays = cast_rays(analytic_depth(cam, [(0.0, 1.0, 1.2)]), cam, LINE)
    sel = (rays.thetas > 0.3) | (rays.thetas < -0.1)
    assert_geometric(cam, rays.thetas[sel], rays.ranges[sel],
                     lambda t: 1.2 / math.sin(t) if t > 0 else math.inf, rtol=0.03)


@pytest.mark.parametrize("dist", [1.8, 2.3])
def test_wall_ahead_with_agent_width(dist):
    cam = authors()
    c = propose(analytic_depth(cam, [(1.0, 0.0, dist)]), cam, Pose(0, 0, 0))
    assert len(c) > 1
    margin = CFG.edge_margin * cam.width
    for x in c[1:]:
        lo, hi = geometric_bounds(cam, x.theta, (dist - CFG.clearance) / math.cos(x.theta), margin)
        lo, hi = (min(CFG.clip_factor * b, CFG.r_max) for b in (lo, hi))
        assert lo * 0.97 <= x.r <= hi * 1.03


def test_explored_map_fan_at_the_authors_view():
    cam = authors()
    pose = Pose(0.0, 0.0, 0.0)
    emap = ExploredMap.around(pose, size_m=10)
    emap.update(analytic_depth(cam), cam, pose)
    assert emap.is_explored([[1.9, 0.0]])[0] and emap.is_explored([[0.2, 0.0]])[0]
    assert not emap.is_explored([[2.2, 0.0]])[0] and not emap.is_explored([[-1.0, 0.0]])[0]
    # the fan spans the rays through the bottom edge: +-atan(cx / (fx (cos p - up sin p)))
    half = float(bottom_edge_thetas(cam, np.array([0]))[0])
    assert emap.explored_area == pytest.approx(half * 4.0, rel=0.06)


# ------------------------------------------------------------- the level camera, unchanged
def column_reference(depth, k: CameraIntrinsics, h: float, columns, tol, window=4, min_nav=3):
    """The column trace of the level-camera decision layer before pitch (commit 2b147fa)."""
    columns = np.asarray(columns, dtype=np.int64)
    kk, hh = len(columns), depth.shape[0]
    d = depth[:, columns]
    rows = np.arange(hh, dtype=np.float32)[:, None]
    slope = (rows + np.float32(0.5) - np.float32(k.cy)) / np.float32(k.fy)
    nav = ((np.abs(np.float32(h) - d * slope) < np.float32(tol)) & (d > 0.0))[::-1]
    win = min(window, hh)
    csum = np.concatenate([np.zeros((1, kk), dtype=np.int32), np.cumsum(nav, axis=0, dtype=np.int32)])
    blocked = (csum[win:] - csum[:-win]) < min(min_nav, win)
    stop = np.where(blocked.any(axis=0), np.argmax(blocked, axis=0), hh - 1)
    idx = np.arange(hh)[:, None]
    last = np.where(nav & (idx <= stop[None, :]), idx, -1).max(axis=0)
    ok = nav[0] & (last >= 0)
    dd = depth[(hh - 1) - np.maximum(last, 0), columns].astype(np.float64)
    lateral = (columns + 0.5 - k.cx) / k.fx
    return np.where(ok, dd * np.sqrt(1.0 + lateral * lateral), 0.0)


def test_level_camera_traces_columns_as_before():
    k = CameraIntrinsics(320, 240, math.radians(79.0))
    cam = Camera(k, 0.88, 0.0)
    rng = np.random.default_rng(0)
    cols = np.arange(0, k.width, 7)
    thetas = bottom_edge_thetas(cam, cols)
    np.testing.assert_array_equal(trace_rays(cam, thetas).cols[0], cols)
    for _ in range(20):
        walls = [(math.cos(a), math.sin(a), c) for a, c in zip(rng.uniform(-1.2, 1.2, 3), rng.uniform(0.8, 4.0, 3), strict=True)]
        d = sanitize_depth(analytic_depth(cam, walls))
        d[rng.random(d.shape) < 0.05] = 0.0  # holes: the window rule matters
        got = free_ranges(d, cam, trace_rays(cam, thetas), 0.2, 4, 3).free  # column_reference's window rule
        np.testing.assert_allclose(got, column_reference(d, k, 0.88, cols, 0.2), rtol=1e-12, atol=0)


# ------------------------------------------------------------- arrows in real houses
def _project_by_hand(cam: Camera, r: float, theta: float) -> tuple[float, float]:
    """Pinhole projection of the landing point written out (no Camera.project)."""
    k = cam.intrinsics
    x, y, z = r * math.cos(theta), r * math.sin(theta), -cam.height
    c, s = math.cos(cam.pitch), math.sin(cam.pitch)
    zc = x * c + z * s
    return k.cx + k.fx * (-y) / zc, k.cy + k.fy * (x * s - z * c) / zc


def test_arrow_tips_are_landing_projections_in_many_houses():
    """Random poses in eight val houses at the default (authors') view, 240x135: every
    drawn arrow ends at its landing point's projection (within 1 px) when that lies in the
    image, else where its ray enters the image at the bottom row; every disc is whole."""
    from compassnav.sim.config import SimConfig
    from compassnav.sim.procedural.scenes import scene_id
    from compassnav.sim.procedural.simulator import ProceduralSimulator

    rng = np.random.default_rng(7)
    style = OverlayStyle()
    n_arrows = n_exact = 0
    with ProceduralSimulator(SimConfig.model_validate({"camera": {"res_factor": 8}})) as sim:
        cam = sim.camera
        _, rad, rim, _, _ = style.sizes(cam.image_height)
        for i in range(8):
            sid = scene_id("val", i)
            house = sim.load_house(sid)
            free = house.navgrid.free_points()
            for p in free[rng.choice(len(free), 6, replace=False)]:
                pose = Pose(float(p[0]), float(p[1]), float(rng.uniform(-math.pi, math.pi)))
                obs = sim.reset_to(sid, pose)
                cands = propose(obs.depth, cam, pose, None, CFG.for_agent(sim.kinematics.config.radius))
                pixels = project_candidates(cands, cam, style)
                draw_candidates(obs.rgb, cands, cam)
                assert set(pixels) == {c.id for c in cands[1:]}
                for c in cands[1:]:
                    u, v = _project_by_hand(cam, c.r, c.theta)
                    tip, label = pixels[c.id].tip, pixels[c.id].label
                    n_arrows += 1
                    if v <= cam.image_height - 1:
                        assert abs(tip[0] - u) <= 1.0 and abs(tip[1] - v) <= 1.0
                        n_exact += 1
                    else:  # nearer than the nearest visible floor: the ray's bottom-row pixel
                        assert tip[1] == cam.image_height - 1
                        u2, v2 = _project_by_hand(cam, 2.0 * c.r, c.theta)  # the ray's line
                        u_bottom = u + (u2 - u) * (cam.image_height - 1 - v) / (v2 - v)
                        assert abs(tip[0] - u_bottom) <= 1.0
                    assert rad + rim <= label[0] <= cam.width - 1 - rad - rim
                    assert rad + rim <= label[1] <= cam.image_height - 1 - rad - rim
    # measured: 239 of 270 landing points in view; the others (wide, short moves) lie
    # nearer than the nearest floor the camera shows (0.35 m ahead, more to the sides)
    assert n_arrows > 100 and n_exact >= 0.8 * n_arrows, (n_arrows, n_exact)
