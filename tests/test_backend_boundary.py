"""The simulator boundary, proved with a second backend: the flat world of ``tests/flatworld.py``
(no import from ``compassnav.sim.procedural``) runs the whole protocol, its analytic depth is
read right by the decision layer's floor geometry, the oracle-greedy agent reaches the goal on
it, and a GenData unit records valid samples on it."""

from __future__ import annotations

import ast
import io
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from compassnav.data.config import GenDataConfig
from compassnav.data.gendata import GenDataAgent
from compassnav.data.schema import validate_sample
from compassnav.decision.apm import cast_rays
from compassnav.decision.config import ActionProposalConfig
from compassnav.decision.geometry import bottom_edge_thetas
from compassnav.rollout import oracle_greedy, summarize
from compassnav.sim.config import AgentConfig, CameraConfig, SimConfig
from compassnav.sim.episodes import sample_objectnav_episodes
from compassnav.sim.geodesic import DistanceFieldCache
from compassnav.sim.kinematics import Kinematics
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Observation, Pose, PrimitiveAction
from flatworld import WALL_HEIGHT, FlatWorldSimulator, empty_room

SMALL = SimConfig(profile="habitat-objectnav", camera=CameraConfig(width=160, height=120))
ROOM = 10.0  # empty_room(): inner faces at x, y = 0.2 and 10.2
LO, HI = 0.2, 0.2 + ROOM


@pytest.fixture(scope="module")
def sim() -> FlatWorldSimulator:
    s = FlatWorldSimulator(SMALL)
    yield s
    s.close()


def _episodes(sim: FlatWorldSimulator, scene: str, k: int, seed: int = 0, cache=None):
    sim.load_scene(scene)
    return sample_objectnav_episodes(scene, sim.navgrid, sim.objects, k, seed, SMALL.episodes,
                                     cache=cache, success_distance=sim.success_distance)


def _check_obs(obs: Observation, sim: FlatWorldSimulator, pose: Pose) -> None:
    h, w = sim.camera.intrinsics.height, sim.camera.intrinsics.width
    assert obs.rgb.shape == (h, w, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (h, w) and obs.depth.dtype == np.float32
    assert obs.instance.shape == (h, w) and obs.instance.dtype == np.int32
    assert obs.pose == pose and np.all(np.isfinite(obs.depth)) and np.all(obs.depth >= 0)


# ----------------------------------------------------------------------------- the protocol


def test_the_flat_world_imports_nothing_from_the_procedural_backend() -> None:
    tree = ast.parse((Path(__file__).parent / "flatworld.py").read_text())
    mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    mods |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not [m for m in mods if m.startswith("compassnav.sim.procedural")]
    assert {m for m in mods if m.startswith("compassnav")} <= {
        "compassnav.sim.config", "compassnav.sim.geodesic", "compassnav.sim.kinematics",
        "compassnav.sim.navgrid", "compassnav.sim.types",
    }


def test_every_protocol_member_behaves() -> None:
    sim = FlatWorldSimulator(SMALL)
    assert sim.scene_id == "" and sim.render_info() == {"renderer": "flatworld-raycast"}
    assert sim.success_distance == 1.0 and sim.camera.height == SMALL.camera.height_m
    assert sim.camera == SMALL.camera.camera()
    assert list(sim.scenes("val")) == ["flat/val/0", "flat/val/1"] and list(sim.scenes("train")) == ["flat/train/0"]
    with pytest.raises(ValueError, match="split"):
        sim.scenes("test")
    with pytest.raises(RuntimeError):
        sim.observe()
    with pytest.raises(ValueError):
        sim.load_scene("flat/val/7")

    # load_scene: grid, objects and kinematics without placing the agent (no frame rendered)
    sim.load_scene("flat/val/0")
    assert isinstance(sim, Simulator)  # after a load: Python < 3.12 probes properties with hasattr
    assert sim.scene_id == "flat/val/0" and sim.renders == 0
    assert isinstance(sim.kinematics, Kinematics) and sim.kinematics.grid is sim.navgrid
    assert sim.kinematics.config == SMALL.agent
    assert {o.category for o in sim.objects} == {"chair", "tv_monitor", "bed", "toilet"}
    for o in sim.objects:  # view points: navigable, within the view-point radius of the box
        vp = o.view_points
        assert len(vp) and sim.navgrid.is_navigable(vp).all()
        gap = np.maximum(np.abs(vp - o.position) - o.size[:2] / 2, 0.0)
        assert np.hypot(gap[:, 0], gap[:, 1]).max() <= SMALL.episodes.view_point_radius + 1e-9

    # reset_to / observe / render_at / step
    free = sim.navgrid.free_points()
    start = Pose(*free[len(free) // 3], 0.0)
    with pytest.raises(ValueError, match="not navigable"):
        sim.reset_to("flat/val/0", Pose(0.05, 0.05, 0.0))  # inside the outer wall
    obs = sim.reset_to("flat/val/0", start)
    _check_obs(obs, sim, start)
    assert sim.pose == start
    np.testing.assert_array_equal(sim.observe().depth, obs.depth)
    elsewhere = Pose(*free[2 * len(free) // 3], 1.0)
    _check_obs(sim.render_at(elsewhere), sim, elsewhere)
    assert sim.pose == start  # render_at does not move the agent
    pose = start
    for action in [PrimitiveAction.TURN_LEFT, PrimitiveAction.MOVE_FORWARD, PrimitiveAction.TURN_RIGHT,
                   PrimitiveAction.MOVE_FORWARD, PrimitiveAction.STOP] + [PrimitiveAction.MOVE_FORWARD] * 40:
        expect = sim.kinematics.step(pose, action)
        res = sim.step(action)
        assert (res.observation.pose, res.collided, res.moved) == expect  # step is kinematics.step
        _check_obs(res.observation, sim, expect[0])
        pose = sim.pose
    assert res.collided and res.moved < SMALL.agent.forward_step  # 40 steps east ran into a wall
    assert math.isclose(sim.kinematics.step(start, PrimitiveAction.TURN_LEFT)[0].yaw, math.radians(30.0))

    # reset(episode) loads another scene; geodesic distance; close
    ep = _episodes(sim, "flat/val/1", 1)[0]
    sim.load_scene("flat/val/0")
    _check_obs(sim.reset(ep), sim, ep.start)
    assert sim.scene_id == "flat/val/1"
    d = sim.geodesic_distance(np.array([[ep.start.x, ep.start.y], [-5.0, -5.0]]), ep.goal_view_points)
    assert math.isclose(d[0], ep.geodesic_distance, rel_tol=1e-9) and d[1] == math.inf
    sim.close()


def test_instance_ids_and_colours_mark_the_goal_objects(sim: FlatWorldSimulator) -> None:
    sim.load_scene("flat/val/0")
    for o in sim.objects:
        vp = o.view_points[len(o.view_points) // 2]
        yaw = math.atan2(o.position[1] - vp[1], o.position[0] - vp[0])
        obs = sim.render_at(Pose(float(vp[0]), float(vp[1]), yaw))
        mask = obs.instance == o.id
        assert mask.sum() > 20, o.category  # a view point sees its object, in the image centre
        assert mask[:, sim.camera.intrinsics.width // 2].any()
        assert set(np.unique(obs.instance)) <= {0} | {x.id for x in sim.objects}
        colours = obs.rgb[mask].astype(int)
        assert (colours.max(axis=0) - colours.min(axis=0)).max() < 80  # one shaded category colour


# ----------------------------------------------------------------------------- depth


def _room_range(x: float, y: float, phi: np.ndarray) -> np.ndarray:
    """Horizontal metres from (x, y) along directions ``phi`` to the empty room's walls."""
    dx, dy = np.cos(phi), np.sin(phi)
    with np.errstate(divide="ignore"):
        tx = np.where(dx > 0, (HI - x) / dx, np.where(dx < 0, (LO - x) / dx, np.inf))
        ty = np.where(dy > 0, (HI - y) / dy, np.where(dy < 0, (LO - y) / dy, np.inf))
    return np.minimum(tx, ty)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -1.1, 2.5])
def test_depth_is_analytic_z_depth_on_an_empty_floor(yaw: float) -> None:
    sim = FlatWorldSimulator(SMALL, maps={"flat/val/0": empty_room(ROOM, ROOM)})
    x, y = 7.2, 5.2
    obs = sim.reset_to("flat/val/0", Pose(x, y, yaw))
    k = sim.camera.intrinsics
    hcam = sim.camera.height
    lat = (np.arange(k.width) + 0.5 - k.cx) / k.fx
    slope = (np.arange(k.height) + 0.5 - k.cy) / k.fy
    theta = bottom_edge_thetas(sim.camera, np.arange(k.width))  # level camera: each column's own ray
    wall_r = _room_range(x, y, yaw + theta)  # (W,)
    with np.errstate(divide="ignore"):
        floor_r = np.where(slope[:, None] > 0, hcam * np.sqrt(1 + lat**2)[None, :] / slope[:, None], np.inf)
    r = np.minimum(floor_r, wall_r[None, :])  # (H, W) horizontal range of what each pixel sees
    # a ray that rises above the wall top at the wall sees nothing (no ceiling): depth 0
    rise = -slope[:, None] / np.sqrt(1 + lat**2)[None, :] * wall_r[None, :]
    r = np.where(hcam + rise > WALL_HEIGHT, 0.0, r)
    assert (r == 0).any() and (r > 0).mean() > 0.5
    np.testing.assert_allclose(obs.depth, r * np.cos(theta)[None, :], rtol=1e-5)  # z-depth = range * cos
    assert (obs.instance == 0).all()
    # the decision layer unprojects floor pixels to height 0 and wall pixels onto the wall
    height = hcam - obs.depth * slope[:, None]
    on_floor = floor_r <= wall_r[None, :]
    on_wall = ~on_floor & (r > 0)
    assert np.abs(height[on_floor]).max() < 1e-4
    assert (height[on_wall] > -1e-4).all() and (height[on_wall] < WALL_HEIGHT + 1e-4).all()


@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.7])
def test_apm_free_ranges_reach_the_wall(yaw: float) -> None:
    """cast_rays (line rays, no agent-width clearance) read each ray's free floor up to the
    wall: the range of the ray's image column to the wall, exactly as ray-box intersection gives."""
    sim = FlatWorldSimulator(SMALL, maps={"flat/val/0": empty_room(ROOM, ROOM)})
    x, y = 7.2, 5.2
    obs = sim.reset_to("flat/val/0", Pose(x, y, yaw))
    rays = cast_rays(obs.depth, sim.camera, ActionProposalConfig(agent_radius=0.0))
    assert len(rays.thetas) > 20
    expected = _room_range(x, y, yaw + bottom_edge_thetas(sim.camera, rays.columns))
    np.testing.assert_allclose(rays.ranges, expected, rtol=1e-4)
    assert np.abs(bottom_edge_thetas(sim.camera, rays.columns) - rays.thetas).max() < 0.02
    # with the agent's width, rays near a side wall only get shorter, never longer
    wide = cast_rays(obs.depth, sim.camera, ActionProposalConfig(agent_radius=SMALL.agent.radius))
    assert (wide.ranges <= rays.ranges + 1e-9).all()


# ----------------------------------------------------------------------------- the agent


def test_oracle_greedy_reaches_the_goal_in_the_flat_world(sim: FlatWorldSimulator) -> None:
    cache = DistanceFieldCache()
    summaries = []
    for scene in ["flat/train/0", "flat/val/0", "flat/val/1"]:
        for ep in _episodes(sim, scene, 4, seed=0, cache=cache):
            summaries.append(summarize(oracle_greedy(sim, ep, fields=cache)))
    assert sum(s.success for s in summaries) >= 11
    assert sum(s.spl > 0 for s in summaries) >= 11
    assert np.mean([s.spl for s in summaries]) > 0.6
    # deterministic: the same episode runs the same way again
    ep = _episodes(sim, "flat/val/1", 1, seed=3, cache=cache)[0]
    assert summarize(oracle_greedy(sim, ep, fields=cache)) == summarize(oracle_greedy(sim, ep, fields=cache))


def test_episode_sampling_is_seeded(sim: FlatWorldSimulator) -> None:
    a, b = (_episodes(sim, "flat/val/0", 3, seed=5) for _ in range(2))
    assert [e.start for e in a] == [e.start for e in b]
    assert all(e.geodesic_distance >= SMALL.episodes.min_geodesic_m for e in a)


def sim_navigable(sim: FlatWorldSimulator, scene: str, points: np.ndarray) -> np.ndarray:
    sim.load_scene(scene)
    return sim.navgrid.is_navigable(points)


def test_a_gendata_unit_runs_on_the_flat_world() -> None:
    cfg = GenDataConfig(split="val", sim=SMALL)
    sim = FlatWorldSimulator(cfg.sim)
    agent = GenDataAgent(sim, cfg, seed=0)
    samples = []
    for scene in sim.scenes("val"):
        for unit, ep in enumerate(_episodes(sim, scene, 2, cache=agent.fields)):
            res = agent.run_episode(ep, unit)
            assert res.stats.error is None and res.stats.success, res.stats
            assert sim.navgrid.is_navigable(np.array([s.pose[:2] for s in res.samples])).all()
            samples += res.samples
    assert len(samples) >= 8 and len({s.sample_id for s in samples}) == len(samples)
    for s in samples:
        validate_sample(s)
        d = s.distances
        # unreachable only where the landing point is off the floor (a default arrow into a wall)
        landings = np.array([c.landing for c in s.candidates])
        reachable = sim_navigable(sim, s.scene_id, landings)
        assert [v is not None and math.isfinite(v) for v in d] == list(reachable), d
        best = min(range(len(d)), key=lambda i: (math.inf if d[i] is None else d[i], i))
        assert s.optimal_id == best and s.candidates[0].id == 0
        assert 0.0 <= s.certainty <= 1.0 and s.scene_id.startswith("flat/val/")
        img = Image.open(io.BytesIO(s.image))
        assert img.size == (160, 120) and np.asarray(img.convert("RGB")).std() > 5


def test_kinematics_follow_the_agent_config() -> None:
    agent = AgentConfig(turn_deg=15.0, forward_step=0.1)
    sim = FlatWorldSimulator(SimConfig(profile="habitat-objectnav", camera=SMALL.camera, agent=agent), maps={"flat/val/0": empty_room(4.0, 4.0)})
    sim.reset_to("flat/val/0", Pose(2.0, 2.0, 0.0))
    assert sim.step(PrimitiveAction.TURN_LEFT).observation.pose.yaw == pytest.approx(math.radians(15.0))
    res = sim.step(PrimitiveAction.MOVE_FORWARD)
    assert res.moved == pytest.approx(0.1) and not res.collided
    # the eroded grid keeps the agent's disc off the walls
    free = sim.navgrid.free_points()
    assert free[:, 0].min() >= LO + agent.radius and free[:, 0].max() <= LO + 4.0 - agent.radius


def test_a_whole_generate_run_on_the_second_backend(tmp_path) -> None:
    """``sim.backend="module:Factory"``: the data pipeline (unit runner, episode sampling over
    the backend's own scene catalogue, writer, manifest) runs on a backend it has never
    heard of, named by import path."""
    import json

    from compassnav.config import load_config
    from compassnav.data.config import GenDataConfig
    from compassnav.data.generate import generate_dataset
    from compassnav.data.writer import iter_samples

    cfg = load_config(GenDataConfig, None, [
        "sim.backend=flatworld:FlatWorldSimulator", "split=val", "episodes_per_scene=2",
        "sim.profile=habitat-objectnav", "sim.camera.width=160", "sim.camera.height=120",
    ])
    manifest = generate_dataset(cfg, episodes=4, seed=0, out=tmp_path / "ds")
    assert manifest["counts"]["units_failed"] == 0 and manifest["counts"]["samples"] > 0
    assert manifest["environment"]["render"]["renderer"] == "flatworld-raycast"
    samples = list(iter_samples(tmp_path / "ds"))
    assert {s.scene_id for s in samples} == {"flat/val/0", "flat/val/1"}
    assert json.loads((tmp_path / "ds" / "manifest.json").read_text())["status"] == "complete"
