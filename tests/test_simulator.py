"""The procedural simulator through its public protocol, and the `compassnav sim` CLI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.config import load_config
from compassnav.sim.config import SimConfig
from compassnav.sim.episode_files import load_episodes
from compassnav.sim.factory import make_simulator
from compassnav.sim.procedural.episode_sets import sample_episode_set
from compassnav.sim.procedural.scenes import scene_id
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Pose, PrimitiveAction

SMALL = ["camera.res_factor=12"]


@pytest.fixture(scope="module")
def sim():
    s = make_simulator(load_config(SimConfig, None, SMALL))
    yield s
    s.close()


def _start(sim) -> Pose:
    episodes, _ = sample_episode_set("objectnav", "val", 1, seed=0, config=sim.config, num_scenes=1)
    return episodes[0].start


def test_simulator_satisfies_protocol_and_observes(sim) -> None:
    pose = _start(sim)
    obs = sim.reset_to(scene_id("val", 0), pose)
    assert isinstance(sim, Simulator)
    assert obs.rgb.shape == (90, 160, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (90, 160) and obs.depth.dtype == np.float32
    assert obs.instance.dtype == np.int32
    assert np.all(obs.depth > 0), "a closed house returns depth everywhere"
    ids = set(np.unique(obs.instance)) - {0}
    assert ids <= {o.id for o in sim.objects}
    assert obs.pose == pose


def test_turns_are_exact_and_forward_moves_a_quarter_metre_or_collides(sim) -> None:
    pose = _start(sim)
    sim.reset_to(scene_id("val", 0), pose)
    r = sim.step(PrimitiveAction.TURN_LEFT)
    assert math.isclose(r.observation.pose.yaw, Pose(0, 0, pose.yaw + math.radians(30)).moved(0).yaw, abs_tol=1e-9)
    assert not r.collided
    for _ in range(40):
        before = sim.pose
        r = sim.step(PrimitiveAction.MOVE_FORWARD)
        travelled = math.hypot(sim.pose.x - before.x, sim.pose.y - before.y)
        assert travelled <= 0.25 + 1e-9
        assert r.collided == (travelled < 0.25 - 1e-5)
        assert bool(sim.navgrid.is_navigable(np.array([[sim.pose.x, sim.pose.y]]))[0])
    stay = sim.pose
    assert sim.step(PrimitiveAction.STOP).observation.pose == stay


def test_same_pose_renders_the_same_frame(sim) -> None:
    pose = _start(sim)
    a = sim.reset_to(scene_id("val", 0), pose)
    b = sim.render_at(pose)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth)


def test_geodesic_distance_is_zero_at_goal_and_at_least_euclidean(sim) -> None:
    episodes, _ = sample_episode_set("objectnav", "val", 3, seed=1, config=sim.config, num_scenes=1)
    ep = episodes[0]
    sim.reset(ep)
    d = sim.geodesic_distance(np.array([ep.start.position]), ep.goal_view_points)[0]
    assert math.isclose(d, ep.geodesic_distance, rel_tol=1e-6)
    assert d >= ep.euclidean_distance - 1e-6
    assert sim.geodesic_distance(ep.goal_view_points[:1], ep.goal_view_points)[0] < 0.05


def test_bad_inputs_are_clear_errors(sim) -> None:
    with pytest.raises(ValueError, match="not navigable"):
        sim.reset_to(scene_id("val", 0), Pose(-50.0, -50.0, 0.0))
    with pytest.raises(ValueError, match="unknown split"):
        sim.reset_to("procedural/holdout/00001", Pose(0, 0, 0))
    with pytest.raises(ValueError, match="out of range"):
        sim.reset_to("procedural/val/99999", Pose(0, 0, 0))
    with pytest.raises(ValueError, match="task"):
        sample_episode_set("pointnav", "val", 1, 0)


runner = CliRunner()


def test_cli_preview_writes_a_panel(tmp_path: Path) -> None:
    out = tmp_path / "p.png"
    res = runner.invoke(app, ["sim", "preview", "--split", "val", "--seed", "3", "--out", str(out), *sum((["--set", s] for s in SMALL), [])])
    assert res.exit_code == 0, res.output
    from PIL import Image

    with Image.open(out) as im:
        assert im.size[0] > 800 and im.size[1] > 600


def test_cli_episodes_round_trip(tmp_path: Path) -> None:
    out = tmp_path / "eps.json.gz"
    res = runner.invoke(app, ["sim", "episodes", "--task", "iin", "--split", "val", "--count", "6", "--seed", "0", "--out", str(out), "--scenes", "2"])
    assert res.exit_code == 0, res.output
    eps = load_episodes(out)
    assert len(eps) == 6 and {e.task for e in eps} == {"iin"}
    assert all(e.goal_image_pose is not None for e in eps)
    assert len({e.scene_id for e in eps}) == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["sim", "preview", "--split", "holdout"], "unknown split"),
        (["sim", "preview", "--seed", "5000"], "out of range"),
        (["sim", "preview", "--set", "camera.widht=3"], "camera.widht"),
        (["sim", "episodes", "--task", "pointnav"], "unknown task"),
        (["sim", "episodes", "--seed", "-1"], "--seed"),
        (["sim", "preview", "--set", "backend=habitat"], "procedural"),
        (["decide", "--set", "backend=habitat", "--steps", "1"], "habitat-sim backend"),
        (["decide", "--seed", "-1"], "--seed"),
    ],
)
def test_cli_bad_input_exits_2_naming_the_value(args: list[str], message: str, tmp_path: Path) -> None:
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "x")])
    assert res.exit_code == 2
    assert message in res.output


@pytest.mark.parametrize(
    "args",
    [
        ["sim", "preview", "--set", "camera.width=64", "--set", "camera.height=48"],
        ["sim", "episodes", "--count", "2", "--scenes", "1"],
        ["reward", "analyze"],
    ],
)
def test_cli_unwritable_output_is_a_one_line_error(args: list[str], tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    res = runner.invoke(app, [*args, "--out", str(blocker / "sub" / "x.png")])
    assert res.exit_code == 2
    assert "error:" in res.output and "Traceback" not in res.output


def test_config_orderings_are_checked_at_load_time() -> None:
    from compassnav.config import ConfigError
    from compassnav.decision.apm import ActionProposalConfig

    with pytest.raises(ConfigError, match=r"episodes: .*min_geodesic_m \(20.0\) must be below max_geodesic_m \(10.0\)"):
        load_config(SimConfig, None, ["episodes.min_geodesic_m=20", "episodes.max_geodesic_m=10"])
    with pytest.raises(ValueError, match="min_navigable"):
        ActionProposalConfig(window=2, min_navigable=3)


def test_geodesic_lookup_of_non_finite_points_is_inf_without_warnings(sim) -> None:
    import warnings

    pose = _start(sim)
    sim.reset_to(scene_id("val", 0), pose)
    goals = np.array([pose.position])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = sim.geodesic_distance(np.array([[np.nan, 1.0], [np.inf, 0.0], pose.position]), goals)
    assert np.isinf(d[:2]).all() and d[2] < 0.05


def test_instance_ids_are_rendered_on_first_read() -> None:
    """The gl frames' ids come from a pass of their own, drawn when first read (the same ids
    as the one-pass render), unless the consumer read the previous frame's ids: then they
    come in the same pass. Pickled with the ids; an error (not a wrong mask) when first read
    after the scene was unloaded."""
    import dataclasses
    import pickle

    from compassnav.sim.procedural.render_gl import GLRenderer
    from compassnav.sim.types import DeferredObservation, Observation

    s = make_simulator(load_config(SimConfig, None, SMALL + ["renderer=gl"]))
    try:
        pose = _start(s)
        sid = scene_id("val", 0)
        first = s.reset_to(sid, pose)
        assert isinstance(first, DeferredObservation) and first.instance_pending
        renderer = s._renderer
        assert isinstance(renderer, GLRenderer)
        rgb, depth, ids = renderer.render(pose)
        assert np.array_equal(first.rgb, rgb) and np.array_equal(first.depth, depth)
        unread = s.render_at(pose)  # the first frame's ids were not read: deferred again
        assert unread.instance_pending
        assert np.array_equal(unread.instance, ids) and not unread.instance_pending
        assert unread.instance is unread.instance  # computed once
        read_next = s.render_at(pose)  # the consumer reads ids: they come in the same pass
        assert not read_next.instance_pending and np.array_equal(read_next.instance, ids)
        back = pickle.loads(pickle.dumps(read_next))
        assert type(back) is Observation and np.array_equal(back.instance, ids)
        moved = dataclasses.replace(read_next, pose=Pose(0.0, 0.0, 0.0))
        assert moved.pose == Pose(0.0, 0.0, 0.0) and np.array_equal(moved.instance, ids)
        again = s.render_at(pose)
        assert not again.instance_pending  # the last frame's ids were read
        skipped = s.render_at(pose)  # ``again``'s were not: deferred
        assert skipped.instance_pending
        s.load_scene(scene_id("val", 1))
        with pytest.raises(RuntimeError, match="before its scene was unloaded"):
            _ = skipped.instance
        assert first.instance_pending  # never read, never drawn
    finally:
        s.close()
