"""FrameMemo: kept frames are served without rendering, the agent's pose is tracked for
replay, memory is bounded, and GenData writes the same dataset with and without it."""

from __future__ import annotations

import numpy as np
import pytest

from compassnav.config import load_config
from compassnav.data import gendata
from compassnav.data.config import GenDataConfig
from compassnav.data.parallel import UnitRunner
from compassnav.sim.config import SimConfig
from compassnav.sim.framememo import FrameMemo, observation_bytes
from compassnav.sim.procedural.simulator import ProceduralSimulator
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Pose, PrimitiveAction

SCENE = "procedural/val/0"
SMALL = ["sim.camera.res_factor=12", "split=val", "units_per_shard=2"]


class CountingSim(ProceduralSimulator):
    renders = 0

    def render_at(self, pose):
        self.renders += 1
        return super().render_at(pose)


@pytest.fixture()
def memo() -> FrameMemo:
    cfg = load_config(SimConfig, None, ["camera.res_factor=12"])
    m = FrameMemo(CountingSim(cfg))
    yield m
    m.close()


def _start(memo: FrameMemo):
    memo.load_scene(SCENE)
    free = memo.navgrid.free_points()
    return Pose(float(free[len(free) // 2, 0]), float(free[len(free) // 2, 1]), 0.3)


def test_is_a_simulator(memo: FrameMemo) -> None:
    memo.load_scene(SCENE)  # the protocol check reads every property
    assert isinstance(memo, Simulator)


def test_kept_frames_are_served_without_rendering(memo: FrameMemo) -> None:
    pose = _start(memo)
    obs = memo.reset_to(SCENE, pose)
    assert memo.sim.renders == 1
    assert memo.reset_to(SCENE, pose) is not obs and memo.sim.renders == 2  # not kept: rendered again
    memo.keep(obs)
    assert memo.reset_to(SCENE, pose) is obs and memo.render_at(pose) is obs and memo.observe() is obs
    assert memo.sim.renders == 2 and memo.hits == 3
    fresh = memo.sim.render_at(pose)  # the kept frame is the frame: rendering is deterministic
    assert all(np.array_equal(a, b) for a, b in zip((obs.rgb, obs.depth, obs.instance), (fresh.rgb, fresh.depth, fresh.instance), strict=True))
    memo.clear()
    assert len(memo) == 0 and memo.reset_to(SCENE, pose) is not obs


def test_the_pose_is_tracked_for_replay_and_step(memo: FrameMemo) -> None:
    """Placed on a kept frame, the wrapped simulator did not move: ``pose`` is the memo's,
    and ``step`` first puts the wrapped simulator there, so it moves as if reset_to rendered."""
    pose = _start(memo)
    obs = memo.reset_to(SCENE, pose)
    memo.keep(obs)
    fx, fy = memo.navgrid.free_points()[0]
    memo.sim.reset_to(SCENE, Pose(float(fx), float(fy), 0.0))  # the wrapped simulator elsewhere
    assert memo.reset_to(SCENE, pose) is obs
    assert memo.pose == pose and memo.sim.pose != pose
    moved = memo.step(PrimitiveAction.TURN_LEFT)
    ref = ProceduralSimulator(memo.sim.config)
    try:
        ref.reset_to(SCENE, pose)
        want = ref.step(PrimitiveAction.TURN_LEFT)
    finally:
        ref.close()
    assert moved.observation.pose == want.observation.pose and memo.pose == want.observation.pose


def test_memory_is_bounded(memo: FrameMemo) -> None:
    pose = _start(memo)
    obs = memo.reset_to(SCENE, pose)
    size = observation_bytes(obs)
    small = FrameMemo(memo.sim, max_bytes=2 * size)
    frames = [memo.sim.render_at(Pose(pose.x, pose.y, yaw)) for yaw in (0.0, 0.5, 1.0)]
    for f in frames:
        small.keep(f)
    assert len(small) == 2 and small.kept(SCENE, frames[0].pose) is None  # the oldest went first
    assert small.kept(SCENE, frames[2].pose) is frames[2]
    none = FrameMemo(memo.sim, max_bytes=0)
    none.keep(obs)
    assert len(none) == 0
    with pytest.raises(ValueError, match="max_bytes"):
        FrameMemo(memo.sim, max_bytes=-1)


def test_gendata_renders_less_and_writes_the_same_samples(monkeypatch: pytest.MonkeyPatch) -> None:
    """Branch starts and rejoins reuse the kept frames: fewer renders, the same samples."""
    out, renders = [], []
    for max_bytes in (0, None):
        if max_bytes is not None:
            monkeypatch.setattr(gendata, "FrameMemo", lambda sim, b=max_bytes: FrameMemo(sim, b))
        else:
            monkeypatch.undo()
        r = UnitRunner(load_config(GenDataConfig, None, SMALL), seed=0)
        counted = CountingSim(r.sim.config)
        r.sim.close()
        r.sim = counted
        r.agent = gendata.GenDataAgent(counted, r.cfg, r.seed, r.fields)
        try:
            out.append([r.run(u) for u in range(4)])
            renders.append(counted.renders)
        finally:
            r.close()
    for a, b in zip(*out, strict=True):
        assert a.stats == b.stats
        assert [(s.sample_id, s.pose, s.candidates, s.image) for s in a.samples] == [
            (s.sample_id, s.pose, s.candidates, s.image) for s in b.samples
        ]
    assert sum(r.stats.branches_run for r in out[0]) > 0
    assert renders[1] < renders[0], renders
