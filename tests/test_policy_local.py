"""The local transformers policy on the tiny offline model (``compassnav.train.tiny``) with
masked decoding (``compassnav.models.decoding``). Skipped until those modules and the
``[train]`` extra are installed; the answer must be one of the offered ids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch  # noqa: F401  (installed by make test: the [dev,train] extras)
import transformers  # noqa: F401  (installed by make test: the [dev,train] extras)

import compassnav.models.decoding  # noqa: F401  (imports transformers)
import compassnav.train.tiny as tiny
from compassnav.config import load_config  # noqa: E402
from compassnav.decision.actions import Candidate, PolarAction, turn_around_candidate  # noqa: E402
from compassnav.eval.config import EvalConfig  # noqa: E402
from compassnav.eval.run import run_eval  # noqa: E402
from compassnav.policy import PolicyInput, Prompt  # noqa: E402
from compassnav.policy.local import LocalConfig, LocalGenerator  # noqa: E402
from compassnav.policy.model import ModelPolicy  # noqa: E402
from compassnav.sim.types import Pose  # noqa: E402


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tiny.build_tiny_model(tmp_path_factory.mktemp("tiny") / "model", seed=0)


def test_masked_answer_is_an_offered_id(checkpoint: Path) -> None:
    pose = Pose(0.0, 0.0, 0.0)
    cands = [turn_around_candidate(pose), Candidate(2, PolarAction(1.0, 0.3), (1.0, 0.3), False)]
    policy = ModelPolicy(LocalGenerator(LocalConfig(path=str(checkpoint), max_new_tokens=24)))
    out = policy.act(PolicyInput(np.full((56, 56, 3), 90, np.uint8), Prompt("system", "choose"), cands))
    assert out.choice in (None, 0, 2) and isinstance(out.text, str)


def test_an_episode_with_the_local_policy(checkpoint: Path, tmp_path: Path) -> None:
    cfg = load_config(EvalConfig, None, ["sim.camera.width=96", "sim.camera.height=72", f"policy=local:{checkpoint}",
                                         "stop=never", "rules.max_decisions=2", "local.max_new_tokens=24"])
    res = run_eval(cfg, 1, tmp_path / "run", progress=False)
    assert res["overall"]["decisions"] == 2 and res["outcomes"]["decision_cap"] == 1
