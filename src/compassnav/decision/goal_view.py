"""The Instance-Image-Goal photo: the goal instance as a narrower camera sees it.

An IIN episode's goal image is rendered from its goal pose. With the authors' 131-degree
decision camera the instance fills a few percent of such a frame, so the photo is the
central crop that a camera of ``goal_image_hfov_deg`` (``EpisodeConfig``; habitat's 79
degrees by default) would see from the same pose: same optical axis, same pixel pitch.
:func:`episode_goal_photo` is the one place an episode's photo is made (GenData, evaluation,
``compassnav decide`` and the server's oracle episodes all call it), so they cannot differ.
"""

from __future__ import annotations

import math

from compassnav.sim.config import EpisodeConfig
from compassnav.sim.protocol import Simulator
from compassnav.sim.types import Camera, Episode, Observation


def goal_photo(obs: Observation, camera: Camera, hfov_deg: float) -> Observation:
    """``obs`` cropped to the central ``hfov_deg`` horizontal field of view (the image's
    aspect ratio kept); unchanged when the camera is not wider than that."""
    k = camera.intrinsics
    want = math.radians(hfov_deg)
    if want >= k.hfov:
        return obs
    frac = math.tan(want / 2.0) / math.tan(k.hfov / 2.0)
    w = max(1, int(round(k.width * frac)))
    h = max(1, int(round(k.height * frac)))
    x0, y0 = (k.width - w) // 2, (k.height - h) // 2
    crop = (slice(y0, y0 + h), slice(x0, x0 + w))
    return Observation(rgb=obs.rgb[crop].copy(), depth=obs.depth[crop].copy(), instance=obs.instance[crop].copy(),
                       pose=obs.pose)


def episode_goal_photo(sim: Simulator, episode: Episode, config: EpisodeConfig) -> Observation:
    """IIN ``episode``'s goal photo: rendered on ``sim`` (its scene loaded) from the episode's
    goal image pose, cropped to ``config.goal_image_hfov_deg``. Raises ``ValueError`` for an
    episode without a goal image pose."""
    if episode.goal_image_pose is None:
        raise ValueError(f"IIN episode {episode.episode_id} has no goal_image_pose")
    sim.load_scene(episode.scene_id)
    return goal_photo(sim.render_at(episode.goal_image_pose), sim.camera, config.goal_image_hfov_deg)
