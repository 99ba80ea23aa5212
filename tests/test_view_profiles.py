"""Named view profiles (sim/config.py): the authors' decision view by default, habitat's
ObjectNav benchmark camera on request; explicit fields win; bad views are refused at
config load naming the field; the overlay scales to the authors' 1920x1080."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compassnav.config import ConfigError, load_config
from compassnav.data.config import GenDataConfig
from compassnav.decision import Candidate, PolarAction
from compassnav.decision.overlay import OverlayStyle, draw_candidates, project_candidates
from compassnav.sim.config import VIEW_PROFILES, SimConfig
from compassnav.sim.types import Pose


def test_default_is_the_authors_view():
    c = SimConfig()
    assert c.profile == "compassnav"
    cam, agent = c.camera, c.agent
    assert (cam.width, cam.height, cam.hfov_deg, cam.height_m, cam.pitch_rad) == (1920, 1080, 131.0, 1.5, -0.45)
    assert (agent.radius, agent.allow_sliding, agent.forward_step, agent.turn_deg) == (0.17, True, 0.25, 30.0)
    camera = c.camera.camera()
    assert camera.pitch == -0.45 and camera.height == 1.5
    assert camera.intrinsics.hfov == pytest.approx(math.radians(131.0))


def test_habitat_objectnav_profile_keeps_the_benchmark_camera():
    c = load_config(SimConfig, None, ["profile=habitat-objectnav"])
    assert (c.camera.width, c.camera.height, c.camera.hfov_deg, c.camera.height_m, c.camera.pitch_rad) == (
        640, 480, 79.0, 0.88, 0.0)
    assert (c.agent.radius, c.agent.allow_sliding, c.agent.forward_step, c.agent.turn_deg) == (0.18, False, 0.25, 30.0)


@pytest.mark.parametrize("factor, size", [(1, (1920, 1080)), (2, (960, 540)), (8, (240, 135)), (12, (160, 90))])
def test_res_factor_divides_the_profile_size(factor, size):
    c = load_config(SimConfig, None, [f"camera.res_factor={factor}"])
    assert (c.camera.width, c.camera.height) == size


def test_explicit_fields_win_and_the_dump_records_the_resolved_view():
    c = load_config(SimConfig, None, ["profile=habitat-objectnav", "camera.width=160", "camera.pitch_rad=-0.2",
                                      "agent.allow_sliding=true"])
    assert (c.camera.width, c.camera.height, c.camera.pitch_rad, c.camera.height_m) == (160, 480, -0.2, 0.88)
    assert c.agent.allow_sliding and c.agent.radius == 0.18
    dump = c.model_dump()
    assert dump["profile"] == "habitat-objectnav" and dump["camera"]["pitch_rad"] == -0.2
    assert SimConfig.model_validate(dump) == c  # the manifest's copy rebuilds the same view
    # the same through a data config's ``sim.`` section
    g = load_config(GenDataConfig, None, ["sim.profile=habitat-objectnav", "sim.camera.res_factor=4"])
    assert (g.sim.camera.width, g.sim.camera.height, g.sim.agent.radius) == (160, 120, 0.18)
    assert g.model_dump()["sim"]["camera"]["width"] == 160


@pytest.mark.parametrize("overrides, field", [
    (["profile=fisheye"], "profile"),
    (["camera.pitch_rad=1.2"], "pitch_rad"),  # looks up: the bottom edge above the horizon
    (["profile=habitat-objectnav", "camera.pitch_rad=0.7"], "pitch_rad"),
    (["camera.height_m=0.1"], "camera.height_m"),  # below the agent's 0.17 m radius
])
def test_bad_views_are_refused_naming_the_field(overrides, field):
    with pytest.raises(ConfigError, match=field):
        load_config(SimConfig, None, overrides)


def test_profiles_share_steps_and_turns():
    assert set(VIEW_PROFILES) == {"compassnav", "habitat-objectnav"}
    for name in VIEW_PROFILES:
        c = SimConfig(profile=name)
        assert (c.agent.forward_step, c.agent.turn_deg) == (0.25, 30.0)


def test_overlay_at_1920x1080_scales_and_keeps_discs_whole():
    """At the authors' full size, discs and lines scale with the height, and a landing point
    near the border still gets a whole disc (moved inside) while its arrow ends on it."""
    camera = SimConfig().camera.camera()
    w, h = camera.width, camera.image_height
    style = OverlayStyle()
    lw, rad, rim, _, _ = style.sizes(h)
    assert lw >= 8 and rad >= 45  # ~4.5% of 1080: legible in the full-size JPEG the model reads
    pose = Pose(0.0, 0.0, 0.0)
    actions = [PolarAction(1.7, 0.0), PolarAction(1.0, 1.05), PolarAction(0.8, -1.1), PolarAction(6.0, 0.6)]
    cands = [Candidate(i + 1, a, a.landing(pose), False) for i, a in enumerate(actions)]
    pixels = project_candidates(cands, camera, style)
    assert set(pixels) == {1, 2, 3, 4}
    for px in pixels.values():
        u, v = px.label
        assert rad + rim <= u <= w - 1 - rad - rim and rad + rim <= v <= h - 1 - rad - rim
    straight = pixels[1]
    assert straight.tip == straight.label and abs(straight.tip[0] - w / 2) <= 1
    img = draw_candidates(np.zeros((h, w, 3), np.uint8), cands, camera)
    for px in pixels.values():  # white disc with a red rim at each label
        u, v = px.label
        assert (img[v, u - rad // 2: u + rad // 2] > 200).all(axis=-1).any()
        assert img[v, u + rad, 0] > 200 and img[v, u + rad, 1] < 80


def test_profile_is_fixed_once_built_and_sections_stay_models():
    """The profile is resolved into camera/agent when the config is built: assigning it
    later would silently leave the camera as it was, so it is refused; assigning another
    field keeps the resolved sections as models."""
    from pydantic import ValidationError

    from compassnav.sim.config import CameraConfig

    c = SimConfig()
    with pytest.raises(ValidationError, match="profile"):
        c.profile = "habitat-objectnav"
    c.renderer = "ray"
    assert isinstance(c.camera, CameraConfig) and c.camera.width == 1920
    built = SimConfig(profile="habitat-objectnav", camera=CameraConfig(width=160))
    assert (built.camera.width, built.camera.height, built.camera.hfov_deg) == (160, 480, 79.0)
