"""Renderers: camera model against analytic geometry, gl/ray agreement, determinism, errors.

The analytic room is built here from boxes so every expected depth follows from the
pinhole model alone: a wall at known distance, floor rows at ``h * fy / (row - cy)``,
the ceiling in the top rows, a box to the agent's left in the image's left half.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from compassnav.sim.mesh import Material, SceneMesh
from compassnav.sim.procedural import render_gl
from compassnav.sim.procedural.render_gl import GLRenderer, GLUnavailableError
from compassnav.sim.procedural.render_ray import RayRenderer
from compassnav.sim.procedural.renderer import Renderer, make_renderer
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

CAM_H = 0.88
HFOV = math.radians(79.0)
ROOM_W, ROOM_D, ROOM_H, WALL_T = 6.0, 4.0, 2.6, 0.1  # room [0, W] x [0, D], walls outside
BOX_FRONT = 3  # id of the low box straight ahead of the analytic pose, below the horizon
BOX_LEFT = 2  # id of the box to the left (+y) of the analytic pose
BOX_ODD_MATERIAL = 4  # id of a box whose material id is unknown to the shaders
UNKNOWN_MATERIAL = 200
ANALYTIC_POSE = Pose(1.0, 2.0, 0.0)  # facing +x, the far wall 5 m ahead
BACKENDS = ("gl", "ray")


def box(lo, hi, color, instance: int, material: int) -> SceneMesh:
    """Axis-aligned box, 4 vertices per face with outward normals."""
    lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
    pos, nrm, faces = [], [], []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            base = len(pos)
            for a, b in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = np.empty(3, np.float32)
                p[axis] = hi[axis] if sign > 0 else lo[axis]
                p[u], p[v] = (hi[u] if a else lo[u]), (hi[v] if b else lo[v])
                pos.append(p)
                n = np.zeros(3, np.float32)
                n[axis] = sign
                nrm.append(n)
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    n_v = len(pos)
    return SceneMesh(
        np.array(pos, np.float32), np.array(nrm, np.float32), np.tile(np.asarray(color, np.uint8), (n_v, 1)),
        np.full(n_v, instance, np.int32), np.full(n_v, material, np.uint8), np.array(faces, np.uint32),
    )  # fmt: skip


def analytic_room() -> SceneMesh:
    w, d, h, t = ROOM_W, ROOM_D, ROOM_H, WALL_T
    return SceneMesh.concatenate([
        box((0, 0, -0.05), (w / 2, d, 0), (150, 105, 60), 0, Material.WOOD_FLOOR),
        box((w / 2, 0, -0.05), (w, d, 0), (200, 200, 195), 0, Material.TILE),
        box((0, 0, h), (w, d, h + 0.05), (240, 240, 240), 0, Material.PLASTER),
        box((-t, -t, 0), (0, d + t, h), (210, 200, 180), 0, Material.PLASTER),
        box((w, -t, 0), (w + t, d + t, h), (180, 190, 210), 0, Material.PLASTER),
        box((0, -t, 0), (w, 0, h), (200, 210, 190), 0, Material.PLASTER),
        box((0, d, 0), (w, d + t, h), (220, 190, 170), 0, Material.PLASTER),
        box((2.0, 3.0, 0), (3.0, 3.8, 0.5), (60, 90, 140), BOX_LEFT, Material.CARPET),
        box((3.5, 1.8, 0), (3.9, 2.2, 0.3), (120, 40, 40), BOX_FRONT, Material.FABRIC),
        box((5.7, 0.3, 1.0), (5.8, 1.0, 1.6), (90, 90, 90), BOX_ODD_MATERIAL, UNKNOWN_MATERIAL),
    ])  # fmt: skip


@pytest.fixture(scope="module")
def intr() -> CameraIntrinsics:
    return CameraIntrinsics(320, 240, HFOV)


@pytest.fixture(scope="module")
def room() -> SceneMesh:
    return analytic_room()


@pytest.fixture(scope="module")
def renderers(room, intr):
    made = {"gl": GLRenderer(room, Camera(intr, CAM_H)), "ray": RayRenderer(room, Camera(intr, CAM_H))}
    yield made
    for r in made.values():
        r.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_shapes_dtypes_and_protocol(renderers, intr, backend):
    r = renderers[backend]
    assert isinstance(r, Renderer)
    rgb, depth, inst = r.render(ANALYTIC_POSE)
    assert rgb.shape == (intr.height, intr.width, 3) and rgb.dtype == np.uint8
    assert depth.shape == (intr.height, intr.width) and depth.dtype == np.float32
    assert inst.shape == (intr.height, intr.width) and inst.dtype == np.int32
    assert rgb.flags.writeable and depth.flags.c_contiguous
    rgb2, _, _ = r.render(Pose(3.0, 2.0, 1.0))
    assert not np.shares_memory(rgb, rgb2), "frames must not alias: callers keep observations"


@pytest.mark.parametrize("backend", BACKENDS)
def test_depth_matches_pinhole_geometry(renderers, intr, backend):
    _, depth, inst = renderers[backend].render(ANALYTIC_POSE)
    h, w = intr.height, intr.width
    mid = h // 2 - 1  # the row just above the horizon sees the far wall over every box
    # z-depth, not ray length: the far-wall row reads the same 5 m across (side walls
    # are 2 m to either side, so columns within +-1.8 m at 5 m see the far wall)
    half = int(1.8 / (ROOM_W - ANALYTIC_POSE.x) * intr.fx)
    far_wall = depth[mid, w // 2 - half : w // 2 + half]
    np.testing.assert_allclose(far_wall, ROOM_W - ANALYTIC_POSE.x, rtol=1e-4)
    # floor rows below the box: depth = camera height * fy / (pixel centre - cy)
    for row in (h - 1, h - 10, h - 30):
        expected = CAM_H * intr.fy / (row + 0.5 - intr.cy)
        np.testing.assert_allclose(depth[row, w // 2], expected, rtol=1e-4)
        assert inst[row, w // 2] == 0
    # row 0 is the image top: the ceiling, (ROOM_H - CAM_H) above the camera
    expected_top = (ROOM_H - CAM_H) * intr.fy / (intr.cy - 0.5)
    np.testing.assert_allclose(depth[0, w // 2], expected_top, rtol=1e-4)
    # facing +y the wall at y = ROOM_D is 2 m away
    _, depth_y, _ = renderers[backend].render(Pose(1.0, 2.0, math.pi / 2))
    np.testing.assert_allclose(depth_y[mid, w // 2], ROOM_D - 2.0, rtol=1e-4)


@pytest.mark.parametrize("backend", BACKENDS)
def test_instance_ids_match_objects(renderers, intr, backend):
    _, depth, inst = renderers[backend].render(ANALYTIC_POSE)
    h = intr.height
    assert set(np.unique(inst)) <= {0, BOX_LEFT, BOX_FRONT, BOX_ODD_MATERIAL}
    # the low box straight ahead: its front face at x = 3.5, under the image centre
    front = inst == BOX_FRONT
    assert front.any()
    rows, cols = np.nonzero(front)
    assert rows.min() > h // 2 and abs(cols.mean() - intr.cx) < 2.0
    np.testing.assert_allclose(depth[front].min(), 3.5 - ANALYTIC_POSE.x, rtol=1e-4)  # front face
    # the box at +y (the agent's left) is drawn in the image's left half
    left_cols = np.nonzero(inst == BOX_LEFT)[1]
    assert len(left_cols) and left_cols.max() < intr.cx
    # the unknown-material box (to the right, -y) renders, shaded as PLAIN
    odd_cols = np.nonzero(inst == BOX_ODD_MATERIAL)[1]
    assert len(odd_cols) and odd_cols.min() > intr.cx


@pytest.mark.parametrize("backend", BACKENDS)
def test_deterministic_frames(renderers, room, intr, backend):
    pose = Pose(2.2, 1.3, -2.1)
    a = renderers[backend].render(pose)
    renderers[backend].render(ANALYTIC_POSE)
    b = renderers[backend].render(pose)
    cls = GLRenderer if backend == "gl" else RayRenderer
    with cls(room, Camera(intr, CAM_H)) as fresh:
        c = fresh.render(pose)
    for x, y, z in zip(a, b, c, strict=True):
        assert np.array_equal(x, y) and np.array_equal(x, z)


@pytest.mark.parametrize("backend", BACKENDS)
def test_materials_draw_patterns(renderers, intr, backend):
    """Floors are textured (planks, tiles), not flat colour; screens and seams differ."""
    rgb, depth, inst = renderers[backend].render(ANALYTIC_POSE)
    h = intr.height
    wood = rgb[h - 20 :, :, 0].astype(float)  # near floor: x < 3, wood
    assert wood.std() > 5.0
    # a flat PLAIN colour under one light is uniform: the odd-material box's face at x = 5.7
    face = (inst == BOX_ODD_MATERIAL) & (np.abs(depth - (5.7 - ANALYTIC_POSE.x)) < 1e-3)
    assert face.sum() > 20
    odd = rgb[face].astype(float)
    assert odd.std(axis=0).max() < 1.0


def test_gl_and_ray_agree_on_analytic_room(renderers):
    for pose in (ANALYTIC_POSE, Pose(4.0, 3.0, -2.5), Pose(2.5, 1.0, 2.0)):
        g, r = renderers["gl"].render(pose), renderers["ray"].render(pose)
        assert (g[2] == r[2]).mean() >= 0.999
        assert np.median(np.abs(g[1] - r[1])) < 1e-3
        assert np.abs(g[0].astype(int) - r[0]).mean() < 1.0


def test_gl_and_ray_agree_on_real_houses():
    """The issue's cross-check: >= 99% instance ids, median depth difference < 1 cm."""
    from compassnav.sim.procedural.house import generate_house

    intr = CameraIntrinsics(160, 120, HFOV)
    rng = np.random.default_rng(0)
    for seed in (3, 11):
        house = generate_house(seed)
        free = house.navgrid.free_points()
        ids = {0} | {o.id for o in house.objects}
        with GLRenderer(house.mesh, Camera(intr, CAM_H), cull_back_faces=True) as gl, \
                RayRenderer(house.mesh, Camera(intr, CAM_H)) as ray:
            agree, ddiff, seen = [], [], set()
            for x, y in free[rng.choice(len(free), 12, replace=False)]:
                pose = Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
                g, r = gl.render(pose), ray.render(pose)
                agree.append((g[2] == r[2]).mean())
                ddiff.append(np.median(np.abs(g[1] - r[1])))
                seen |= set(np.unique(g[2]).tolist())
                assert (g[1] > 0).all(), "a closed house has a surface behind every pixel"
        assert min(agree) >= 0.99, (seed, agree)
        assert max(ddiff) < 0.01, (seed, ddiff)
        assert seen <= ids and len(seen) > 1


def test_empty_mesh_renders_nothing(intr):
    for cls in (GLRenderer, RayRenderer):
        with cls(SceneMesh.empty(), Camera(intr, CAM_H)) as r:
            rgb, depth, inst = r.render(ANALYTIC_POSE)
        assert not rgb.any() and not depth.any() and not inst.any()


def test_close_twice_and_render_after_close(room, intr):
    for cls in (GLRenderer, RayRenderer):
        r = cls(room, Camera(intr, CAM_H))
        r.close()
        r.close()
        with pytest.raises(RuntimeError, match="after close"):
            r.render(ANALYTIC_POSE)


def test_make_renderer_backends(room, intr):
    with pytest.raises(ValueError, match="'vulkan'"):
        make_renderer(room, Camera(intr, CAM_H), backend="vulkan")
    for name, cls in (("gl", GLRenderer), ("ray", RayRenderer), ("auto", GLRenderer)):
        r = make_renderer(room, Camera(intr, CAM_H), backend=name)
        assert isinstance(r, cls)
        r.close()


def test_auto_falls_back_to_ray_with_a_warning(room, intr, monkeypatch):
    def no_egl(*args, **kwargs):
        raise GLUnavailableError("cannot create a headless EGL OpenGL 3.3 context: libEGL missing")

    monkeypatch.setattr(render_gl.GLRenderer, "__init__", no_egl)
    with pytest.warns(RuntimeWarning, match="libEGL missing"):
        r = make_renderer(room, Camera(intr, CAM_H), backend="auto")
    assert isinstance(r, RayRenderer)
    r.close()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(GLUnavailableError):
            make_renderer(room, Camera(intr, CAM_H), backend="gl")


# ---------------------------------------------------------------- the authors' pitched view
AUTHORS_PITCH = -0.45  # rad, looking down (the authors' Navigation/ config)
AUTHORS_HFOV = math.radians(131.0)
AUTHORS_CAM_H = 1.5


def authors_camera(width: int = 240, height: int = 135) -> Camera:
    """The compassnav profile's camera at 1920x1080 / 8 (CPU-sized)."""
    return Camera(CameraIntrinsics(width, height, AUTHORS_HFOV), AUTHORS_CAM_H, AUTHORS_PITCH)


@pytest.mark.parametrize("backend", BACKENDS)
def test_pitched_depth_matches_geometry(room, backend):
    """Facing the far wall 5 m ahead, the centre column sees floor, then the wall: the
    floor pixel at row coordinate v has z-depth h / (yc cos p - sin p), a wall pixel
    5 / (cos p + yc sin p), with yc = (v - cy) / fy and p the (negative) pitch."""
    cam = authors_camera()
    k = cam.intrinsics
    cls = GLRenderer if backend == "gl" else RayRenderer
    with cls(room, cam) as r:
        _, depth, inst = r.render(ANALYTIC_POSE)
    p, col = AUTHORS_PITCH, k.width // 2
    yc = (np.arange(k.height) + 0.5 - k.cy) / k.fy
    floor = cam.height / (yc * math.cos(p) - math.sin(p))
    wall = (ROOM_W - ANALYTIC_POSE.x) / (math.cos(p) + yc * math.sin(p))
    # the floor in front of the low box (x < 3.5) and the wall above the box's top
    rows_floor = [r_ for r_ in range(k.height) if 0 < floor[r_] * (math.cos(p) + yc[r_] * math.sin(p)) < 2.0]
    rows_wall = [r_ for r_ in range(k.height) if 0 < wall[r_] and cam.point_height(yc[r_] * k.fy + k.cy, wall[r_]) > 0.6
                 and cam.point_height(yc[r_] * k.fy + k.cy, wall[r_]) < ROOM_H - 0.1]
    assert len(rows_floor) > 10 and len(rows_wall) > 10
    np.testing.assert_allclose(depth[rows_floor, col], floor[rows_floor], rtol=1e-4)
    np.testing.assert_allclose(depth[rows_wall, col], wall[rows_wall], rtol=1e-4)
    assert (inst[rows_floor, col] == 0).all()
    # unprojecting the depth image gives the floor at height 0 on those pixels
    pts = cam.unproject(col + 0.5, np.asarray(rows_floor) + 0.5, depth[rows_floor, col])
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-4)


def test_gl_and_ray_agree_at_the_authors_view(room):
    cam = authors_camera()
    with GLRenderer(room, cam) as gl, RayRenderer(room, cam) as ray:
        for pose in (ANALYTIC_POSE, Pose(4.0, 3.0, -2.5), Pose(2.5, 1.0, 2.0)):
            g, r = gl.render(pose), ray.render(pose)
            assert (g[2] == r[2]).mean() >= 0.999
            assert np.median(np.abs(g[1] - r[1])) < 1e-3
            assert np.abs(g[0].astype(int) - r[0]).mean() < 1.0


def test_gl_and_ray_agree_on_real_houses_at_the_authors_view():
    """The issue's cross-check at pitch -0.45 rad, HFOV 131 deg: >= 99% instance ids,
    median depth difference < 1 cm."""
    from compassnav.sim.procedural.house import generate_house

    cam = authors_camera()
    rng = np.random.default_rng(1)
    for seed in (3, 11):
        house = generate_house(seed)
        free = house.navgrid.free_points()
        with GLRenderer(house.mesh, cam, cull_back_faces=True) as gl, RayRenderer(house.mesh, cam) as ray:
            agree, ddiff = [], []
            for x, y in free[rng.choice(len(free), 12, replace=False)]:
                pose = Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
                g, r = gl.render(pose), ray.render(pose)
                agree.append((g[2] == r[2]).mean())
                ddiff.append(np.median(np.abs(g[1] - r[1])))
                assert (g[1] > 0).all(), "a closed house has a surface behind every pixel"
        assert min(agree) >= 0.99, (seed, agree)
        assert max(ddiff) < 0.01, (seed, ddiff)


# ---------------------------------------------------------------- per-material programs
def test_material_runs_keep_the_draw_order(room):
    faces = render_gl.occluders_first(room)
    runs = render_gl.material_runs(room, faces)
    # contiguous, in order, covering every index once
    assert runs[0][1] == 0 and sum(count for _, _, count in runs) == faces.size
    assert all(a[1] + a[2] == b[1] for a, b in zip(runs, runs[1:], strict=False))
    assert all(a[0] != b[0] for a, b in zip(runs, runs[1:], strict=False))  # a run is maximal
    mats = room.material[faces[:, 0]].astype(int)
    assert (mats == UNKNOWN_MATERIAL).any()
    shaded_as = np.where(mats == UNKNOWN_MATERIAL, Material.PLAIN, mats)  # the shaders' fallback
    for material, first, count in runs:
        assert (shaded_as[first // 3 : (first + count) // 3] == material).all()
    assert render_gl.material_runs(SceneMesh.empty(), np.empty((0, 3), np.uint32)) == []


def test_per_material_programs_draw_the_generic_shaders_pixels(room):
    """The specialised programs fold each material's pattern in at compile time: the same
    depth and instance ids bit for bit, and the same colours up to a rare last-bit rounding
    (the compiler's folds, e.g. ``mix(a, b, 1.0) -> b``)."""
    from compassnav.sim.procedural.house import generate_house

    rng = np.random.default_rng(2)
    meshes = [(room, [ANALYTIC_POSE, Pose(4.0, 3.0, -2.5), Pose(2.5, 1.0, 2.0)])]
    for seed in (3, 8):
        house = generate_house(seed)
        free = house.navgrid.free_points()
        poses = [Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
                 for x, y in free[rng.choice(len(free), 4, replace=False)]]
        meshes.append((house.mesh, poses))
    for cam in (authors_camera(480, 270), Camera(CameraIntrinsics(320, 240, HFOV), CAM_H)):
        for mesh, poses in meshes:
            with GLRenderer(mesh, cam, per_material=False) as generic, GLRenderer(mesh, cam) as special:
                for pose in poses:
                    (rgb_g, depth_g, inst_g), (rgb_s, depth_s, inst_s) = generic.render(pose), special.render(pose)
                    assert np.array_equal(depth_g, depth_s) and np.array_equal(inst_g, inst_s)
                    diff = np.abs(rgb_g.astype(int) - rgb_s)
                    assert diff.max() <= 1 and (diff > 0).any(axis=2).mean() < 1e-5


def test_split_passes_draw_the_one_pass_arrays(room):
    """``render_color_depth`` + ``render_instance`` (two passes, the ids skipped where no one
    reads them) give exactly ``render``'s arrays."""
    from compassnav.sim.procedural.house import generate_house

    rng = np.random.default_rng(4)
    house = generate_house(11)
    free = house.navgrid.free_points()
    poses = [Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
             for x, y in free[rng.choice(len(free), 5, replace=False)]]
    for mesh, where in ((room, [ANALYTIC_POSE, Pose(4.0, 3.0, -2.5)]), (house.mesh, poses), (SceneMesh.empty(), [ANALYTIC_POSE])):
        for per_material in (True, False):
            with GLRenderer(mesh, authors_camera(320, 180), per_material=per_material) as r:
                for pose in where:
                    rgb, depth, ids = r.render(pose)
                    rgb2, depth2 = r.render_color_depth(pose)
                    ids2 = r.render_instance(pose)
                    assert np.array_equal(rgb, rgb2) and np.array_equal(depth, depth2) and np.array_equal(ids, ids2)


def test_set_mesh_draws_what_a_fresh_renderer_draws(room):
    """A renderer moved to another mesh (the simulator's next scene) draws exactly what a
    renderer built for that mesh draws, and back; ``generation`` counts the meshes."""
    from compassnav.sim.procedural.house import generate_house

    cam = authors_camera(240, 135)
    house = generate_house(3)
    pose = Pose(*(float(v) for v in house.navgrid.free_points()[50]), 0.7)
    with GLRenderer(room, cam) as moved, GLRenderer(house.mesh, cam) as fresh:
        first = moved.render(ANALYTIC_POSE)
        g = moved.generation
        moved.set_mesh(house.mesh)
        assert moved.generation == g + 1
        for a, b in zip(moved.render(pose), fresh.render(pose), strict=True):
            assert np.array_equal(a, b)
        assert np.array_equal(moved.render_instance(pose), fresh.render(pose)[2])
        moved.set_mesh(SceneMesh.empty())
        assert not moved.render(pose)[1].any()
        moved.set_mesh(room)
        for a, b in zip(moved.render(ANALYTIC_POSE), first, strict=True):
            assert np.array_equal(a, b)
    with pytest.raises(RuntimeError, match="after close"):
        moved.set_mesh(room)


def test_deferred_ids_may_be_read_from_another_thread(room):
    """Passes are serialised: an ids pass from a worker thread (a deferred read) while the
    main thread renders gives the same arrays as when alone."""
    from concurrent.futures import ThreadPoolExecutor

    cam = authors_camera(240, 135)
    poses = [ANALYTIC_POSE, Pose(4.0, 3.0, -2.5), Pose(2.5, 1.0, 2.0)] * 4
    with GLRenderer(room, cam) as r:
        want = [r.render(p) for p in poses]
        with ThreadPoolExecutor(2) as pool:
            ids = list(pool.map(r.render_instance, poses))
            frames = [r.render_color_depth(p) for p in poses]
        for (rgb, depth, inst), got_ids, (rgb2, depth2) in zip(want, ids, frames, strict=True):
            assert np.array_equal(inst, got_ids) and np.array_equal(rgb, rgb2) and np.array_equal(depth, depth2)


# ---------------------------------------------------------------- frustum culling
def test_frustum_culling_skips_chunks_and_keeps_every_pixel():
    """Chunks wholly outside the view are not drawn, and the frames (colour, depth, ids,
    every pass) are bit for bit those of drawing all faces."""
    from compassnav.sim.procedural.house import generate_house

    cam = authors_camera()
    house = generate_house(3)
    free = house.navgrid.free_points()
    rng = np.random.default_rng(2)
    with GLRenderer(house.mesh, cam, cull_back_faces=True) as gl:
        chunks = gl._chunks
        assert chunks is not None and len(chunks.starts) > 1
        assert chunks.starts[0] == 0 and chunks.ends[-1] == len(house.mesh.faces)
        assert (chunks.starts[1:] == chunks.ends[:-1]).all()
        skipped = 0
        for x, y in free[rng.choice(len(free), 6, replace=False)]:
            pose = Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
            skipped += int((~chunks.visible(render_gl.view_projection(pose, cam))).sum())
            culled = (*gl.render(pose), *gl.render_color_depth(pose), gl.render_instance(pose))
            gl._chunks = None
            full = (*gl.render(pose), *gl.render_color_depth(pose), gl.render_instance(pose))
            gl._chunks = chunks
            for a, b in zip(culled, full, strict=True):
                np.testing.assert_array_equal(a, b)
        assert skipped > 0  # a wide view still leaves part of a house behind the camera
