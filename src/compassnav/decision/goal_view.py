"""The Instance-Image-Goal photo: the goal instance as a narrower camera sees it.

An IIN episode's goal image is rendered from its goal pose. With the authors' 131-degree
decision camera the instance fills a few percent of such a frame, so the photo is the
central crop that a camera of ``goal_image_hfov_deg`` (``EpisodeConfig``; habitat's 79
degrees by default) would see from the same pose: same optical axis, same pixel pitch.
"""

from __future__ import annotations

import math

from compassnav.sim.types import Camera, Observation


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
