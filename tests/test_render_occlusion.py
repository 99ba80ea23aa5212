"""Occlusion culling by the walls (sim/procedural/occlusion.py): which pieces a camera
cannot see past floor-to-ceiling walls, and that the gl renderer drawing without them
gives every frame bit for bit, on primitive and catalog houses."""

from __future__ import annotations

import numpy as np
import pytest

from compassnav.sim.assets import catalogs_installed
from compassnav.sim.config import SimConfig
from compassnav.sim.factory import make_simulator
from compassnav.sim.procedural.occlusion import WallOcclusion
from compassnav.sim.procedural.render_gl import GLRenderer, GLUnavailableError, view_projection
from compassnav.sim.types import Pose

H = 2.6  # wall height of the toy scenes
CAMERA = np.array([0.0, 0.0, 1.25])


def _piece(x0, y0, x1, y1, z0=0.0, z1=1.0):
    return [x0, y0, z0], [x1, y1, z1]


def _hidden(walls, pieces, eye=CAMERA) -> list[bool]:
    """Per piece (one chunk each, instances 1..n): whether the walls drop it."""
    lo, hi = zip(*pieces, strict=True)
    occ = WallOcclusion(np.array(walls, float), np.arange(1, len(pieces) + 1), np.array(lo), np.array(hi))
    return [not v for v in occ.visible(eye)]


WALL = [2.0, -3.0, 0.0, 2.12, 3.0, H]  # a wall across +x, 2 m ahead


def test_a_piece_behind_a_wall_is_dropped_and_one_before_it_or_beside_it_is_not() -> None:
    behind, before, beside = _piece(3.0, -0.5, 3.8, 0.5), _piece(1.0, -0.5, 1.8, 0.5), _piece(3.0, 3.5, 3.8, 4.5)
    assert _hidden([WALL], [behind, before, beside]) == [True, False, False]


def test_a_gap_between_two_walls_lets_a_piece_through() -> None:
    left, right = [2.0, -3.0, 0.0, 2.12, -0.05, H], [2.0, 0.05, 0.0, 2.12, 3.0, H]  # a 10 cm slit at y = 0
    far = _piece(5.0, -0.3, 5.4, 0.3)
    assert _hidden([left, right], [far]) == [False]
    assert _hidden([left, right], [_piece(5.0, 1.0, 5.4, 1.6)]) == [True]  # only seen through the wall


def test_a_piece_touching_the_wall_behind_is_dropped_only_beyond_the_margin() -> None:
    flush = _piece(2.12, -0.5, 2.6, 0.5)  # against the wall's far face: all of it behind the wall
    into = _piece(2.05, -0.5, 2.6, 0.5)  # reaching into the wall: its nearest point is not beyond it
    assert _hidden([WALL], [flush, into]) == [True, False]


def test_what_the_rule_does_not_cover_is_kept() -> None:
    behind = _piece(3.0, -0.5, 3.8, 0.5)
    assert _hidden([[*WALL[:5], 1.0]], [behind]) == [False]  # a low wall: the camera sees over it
    assert _hidden([WALL], [_piece(3.0, -0.5, 3.8, 0.5, z1=H + 0.5)]) == [False]  # higher than the walls
    assert _hidden([WALL], [_piece(-0.5, -0.5, 0.5, 0.5)]) == [False]  # the camera stands in its box
    assert _hidden([WALL], [behind], eye=np.array([2.06, 0.0, 1.25])) == [False]  # the camera in the wall
    occ = WallOcclusion(np.array([WALL]), np.array([0, 0]), np.array([[3.0, -0.5, 0.0]] * 2), np.array([[3.8, 0.5, 1.0]] * 2))
    assert occ.visible(CAMERA).all()  # the structure (instance 0) is never dropped


def test_a_piece_is_dropped_whatever_the_angles_wrap() -> None:
    """Walls and pieces straddling the +-pi direction (the -x axis) behind the camera."""
    wall = [-2.12, -3.0, 0.0, -2.0, 3.0, H]
    assert _hidden([wall], [_piece(-3.8, -0.5, -3.0, 0.5), _piece(-1.5, -0.5, -1.0, 0.5)]) == [True, False]


def _poses(sim, n: int, seed: int) -> list[Pose]:
    rng = np.random.default_rng(seed)
    free = sim.navgrid.free_points()
    return [Pose(float(p[0]), float(p[1]), float(rng.uniform(-np.pi, np.pi))) for p in free[rng.choice(len(free), n, replace=False)]]


@pytest.mark.parametrize("furniture", ["primitives", "catalog"])
def test_frames_are_the_same_with_and_without_occlusion_culling(furniture) -> None:
    if furniture == "catalog" and not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed (Debian: apt install sweethome3d-furniture)")
    sim = make_simulator(SimConfig(camera={"res_factor": 4}, house={"furniture": furniture}, renderer="ray"))
    dropped = drawn = 0
    try:
        for house in range(2 if furniture == "primitives" else 1):  # a catalog house takes ~6 s to build
            sim.load_scene(f"procedural/val/{house:05d}")
            mesh = sim._house.mesh  # noqa: SLF001 - the house's own mesh, as the simulator uploads it
            assert mesh.occluders is not None and len(mesh.occluders)
            try:
                on = GLRenderer(mesh, sim.camera, cull_back_faces=True)
            except GLUnavailableError as exc:
                pytest.skip(f"no EGL: {exc}")
            off = GLRenderer(mesh, sim.camera, cull_back_faces=True, occlusion_culling=False)
            with on, off:
                for pose in _poses(sim, 8, house):
                    for a, b in ((on.render(pose), off.render(pose)), (on.render_color_depth(pose), off.render_color_depth(pose)),
                                 ((on.render_instance(pose),), (off.render_instance(pose),))):
                        assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), pose
                    frustum = on._chunks.visible(view_projection(pose, sim.camera))  # noqa: SLF001
                    kept = on._occlusion.visible(sim.camera.world_axes(pose)[0])  # noqa: SLF001
                    faces = on._chunks.ends - on._chunks.starts  # noqa: SLF001
                    dropped += int(faces[frustum & ~kept].sum())
                    drawn += int(faces[frustum].sum())
    finally:
        sim.close()
    assert dropped > 0.2 * drawn  # the walls hide a good share of what the frustum keeps (~40% measured)


def _segment_crosses(c: np.ndarray, q: np.ndarray, box) -> bool:
    """Whether the floor segment c -> q passes through the inside of the box (x0, y0, _, x1, y1, _)."""
    t_in, t_out = 0.0, 1.0
    for axis, (lo, hi) in enumerate(((box[0], box[3]), (box[1], box[4]))):
        d = q[axis] - c[axis]
        if abs(d) < 1e-12:
            if not lo < c[axis] < hi:
                return False
            continue
        t0, t1 = (lo - c[axis]) / d, (hi - c[axis]) / d
        t_in, t_out = max(t_in, min(t0, t1)), min(t_out, max(t0, t1))
    return t_in < t_out


def test_every_point_of_a_dropped_piece_is_seen_only_through_a_wall() -> None:
    """Random walls and pieces: each dropped piece's points (corners and 60 random ones)
    are reached from the camera only across a wall, and the rule drops a fair share."""
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(40):
        walls = []
        for _ in range(6):
            x, y, long = rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(1, 6)
            walls.append([x, y, 0.0, x + long, y + 0.12, H] if rng.random() < 0.5 else [x, y, 0.0, x + 0.12, y + long, H])
        pieces = []
        for _ in range(12):
            x, y = rng.uniform(-7, 7, 2)
            pieces.append(_piece(x, y, x + rng.uniform(0.2, 1.5), y + rng.uniform(0.2, 1.5)))
        eye = np.array([*rng.uniform(-1, 1, 2), 1.25])
        if any(w[0] <= eye[0] <= w[3] and w[1] <= eye[1] <= w[4] for w in walls):
            continue
        for (lo, hi), gone in zip(pieces, _hidden(walls, pieces, eye), strict=True):
            if not gone:
                continue
            pts = np.vstack([[lo[0], lo[1]], [hi[0], lo[1]], [lo[0], hi[1]], [hi[0], hi[1]],
                             rng.uniform(lo[:2], hi[:2], (60, 2))])
            for q in pts:
                assert any(_segment_crosses(eye[:2], q, w) for w in walls), (eye, lo, hi, q)
            checked += 1
    assert checked >= 20
