"""The IIN goal photo is the central crop a narrower camera sees (same axis, same pixels)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from compassnav.config import load_config
from compassnav.data.config import GenDataConfig
from compassnav.data.parallel import UnitRunner
from compassnav.decision.goal_view import episode_goal_photo, goal_photo
from compassnav.sim import SimConfig, make_simulator
from compassnav.sim.episodes import split_episode
from compassnav.sim.types import Camera, CameraIntrinsics, Observation, Pose


def test_crop_keeps_the_rays_of_the_narrower_camera() -> None:
    k = CameraIntrinsics(480, 270, math.radians(131.0))
    cols = np.broadcast_to(np.arange(480), (270, 480))
    obs = Observation(np.zeros((270, 480, 3), np.uint8), cols.astype(np.float32), cols.astype(np.int32), Pose(0, 0, 0))
    photo = goal_photo(obs, Camera(k, 1.5, -0.45), 79.0)
    w = photo.rgb.shape[1]
    assert w == round(480 * math.tan(math.radians(39.5)) / math.tan(math.radians(65.5)))
    assert photo.rgb.shape[0] == round(270 * w / 480)
    # the crop's edge columns look along +-39.5 degrees of the original camera
    edge = photo.instance[0, -1] + 0.5
    assert abs(math.degrees(math.atan((edge - k.cx) / k.fx)) - 39.5) < 0.5
    assert goal_photo(obs, Camera(k, 1.5), 140.0) is obs  # a wider photo than the camera: unchanged


def test_iin_samples_at_the_authors_view() -> None:
    """At 131 degrees the whole frame showed the instance too small for the coverage filter
    (no IIN sample in the demo); the goal photo brings them back."""
    r = UnitRunner(load_config(GenDataConfig, None, ["task=iin", "split=train", "sim.camera.res_factor=8"]), seed=0)
    try:
        results = [r.run(u) for u in range(4)]
    finally:
        r.close()
    assert sum(res.stats.samples for res in results) > 0
    assert sum(res.stats.filtered.get("goal_image_coverage", 0) for res in results) < len(results)


def test_an_episodes_goal_photo_is_made_in_one_place() -> None:
    """GenData, evaluation, ``decide`` and the server's oracle episodes all call
    ``episode_goal_photo``: the crop of the frame rendered at the episode's goal image pose."""
    cfg = SimConfig.model_validate({"camera": {"res_factor": 16}})
    sim = make_simulator(cfg)
    try:
        ep = split_episode(sim, "val", 0, "iin", 0, cfg.episodes)
        photo = episode_goal_photo(sim, ep, cfg.episodes)
        want = goal_photo(sim.render_at(ep.goal_image_pose), sim.camera, cfg.episodes.goal_image_hfov_deg)
        np.testing.assert_array_equal(photo.rgb, want.rgb)
        np.testing.assert_array_equal(photo.instance, want.instance)
        assert photo.rgb.shape[1] < sim.camera.width  # cropped to 79 degrees of the 131-degree view
        wide = cfg.episodes.model_copy(update={"goal_image_hfov_deg": 160.0})
        assert episode_goal_photo(sim, ep, wide).rgb.shape == (sim.camera.image_height, sim.camera.width, 3)
        with pytest.raises(ValueError, match="no goal_image_pose"):
            episode_goal_photo(sim, replace(ep, goal_image_pose=None), cfg.episodes)
    finally:
        sim.close()
