"""One model input for data and policy: a GenData sample shows the model exactly what the
Navigator shows a policy at the same state (same episode, same decision step), for
ObjectNav and for IIN's composite view."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from compassnav.config import load_config
from compassnav.data.config import GenDataConfig
from compassnav.data.gendata import encode_image
from compassnav.data.parallel import UnitRunner
from compassnav.decision.actions import Candidate, PolarAction
from compassnav.decision.model_input import model_input, num_actions
from compassnav.policy.base import PolicyInput, PolicyOutput
from compassnav.policy.history import History, HistoryConfig
from compassnav.policy.navigator import Navigator
from compassnav.policy.rules import EpisodeRules
from compassnav.policy.stop import NeverStop
from compassnav.sim.types import Pose

SMALL = ["sim.camera.res_factor=12", "split=val", "image_format=png", "backtracking.enabled=false"]


class Shown:
    """A policy that keeps what the Navigator gave it (the input is what is tested)."""

    name = "shown"

    def __init__(self) -> None:
        self.inputs: list[PolicyInput] = []

    def begin_episode(self, episode_id: str) -> None:
        pass

    def act(self, inp: PolicyInput) -> PolicyOutput:
        self.inputs.append(inp)
        return PolicyOutput("<answer>0</answer>", 0)

    def close(self) -> None:
        pass


def _rgb(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


@pytest.mark.parametrize("task", ["objectnav", "iin"])
def test_a_gendata_sample_is_what_the_navigator_shows_at_that_state(task: str) -> None:
    cfg = load_config(GenDataConfig, None, [*SMALL, f"task={task}"])
    runner = UnitRunner(cfg, seed=0)
    try:
        result = runner.run(0)
        samples = result.samples
        assert len(samples) >= 3, result.stats
        ep = runner.episode(0)
        sim = runner.sim
        sim.load_scene(ep.scene_id)
        checked = 0
        for s in (samples[0], samples[len(samples) // 2], samples[-1]):
            assert s.episode_id == ep.episode_id
            pose = Pose(*s.pose)
            rgb = sim.render_at(pose).rgb  # the state of decision s.step
            cands = [Candidate(c.id, PolarAction(c.r, c.theta), c.landing, c.explored) for c in s.candidates]
            goal_rgb = _rgb(s.goal_image) if s.goal_image is not None else None  # PNG: the very pixels
            policy = Shown()
            nav = Navigator(policy, NeverStop(), EpisodeRules(), History(HistoryConfig()), sim.camera, ep.task,
                            ep.goal_category, goal_rgb=goal_rgb, offer_turn_around_always=True)
            decision = nav.decide(rgb, pose, cands)
            nav.close()
            shown = policy.inputs[0]
            assert decision.nav is shown
            assert (shown.prompt.system, shown.prompt.user) == (s.system_prompt, s.user_prompt)
            assert np.array_equal(shown.image, _rgb(s.image))
            assert encode_image(shown.image, cfg) == s.image  # byte for byte, as written
            if task == "iin":  # the composite: wider than the view by the goal image and its border
                assert shown.image.shape[1] > sim.camera.intrinsics.width
            checked += 1
        assert checked == 3
    finally:
        runner.close()


def test_the_prompt_counts_the_turn_around_even_when_its_cooldown_hides_it() -> None:
    """Action 0 is part of the count the prompt names (``num_arrows`` = arrows), offered or not."""
    arrows = [Candidate(i, PolarAction(1.0, 0.1 * i), (1.0, 0.0), False) for i in (1, 2, 3)]
    turn = Candidate(0, PolarAction(0.0, np.pi), (0.0, 0.0), True)
    assert num_actions([turn, *arrows]) == num_actions(arrows) == 4
    cfg = load_config(GenDataConfig, None, SMALL)
    runner = UnitRunner(cfg, seed=0)
    try:
        rgb = np.zeros((runner.sim.camera.intrinsics.height, runner.sim.camera.intrinsics.width, 3), np.uint8)
        with_turn = model_input(rgb, [turn, *arrows], runner.sim.camera, "objectnav", "chair")
        without = model_input(rgb, arrows, runner.sim.camera, "objectnav", "chair")
    finally:
        runner.close()
    assert "has 3 potential actions" in with_turn.prompt.user and with_turn.prompt == without.prompt
    assert not np.array_equal(with_turn.image, without.image)  # the TURN AROUND disc is drawn or not
