"""The reward package stays pure: numpy + our config only, and the CLI imports lazily."""

from __future__ import annotations

import json
import subprocess
import sys

PROBE = """
import json, sys
import compassnav.reward, compassnav.reward.analysis, compassnav.reward.adapters
import compassnav.cli.reward
ours = sorted(m for m in sys.modules if m.startswith("compassnav.")
              and not m.startswith(("compassnav.reward", "compassnav.cli")))
heavy = sorted(m for m in ("matplotlib", "torch", "trl", "transformers") if m in sys.modules)
print(json.dumps({"ours": ours, "heavy": heavy}))
"""


def test_reward_imports_only_config_and_no_heavy_modules() -> None:
    out = subprocess.run([sys.executable, "-c", PROBE], check=True, capture_output=True, text=True)
    found = json.loads(out.stdout)
    assert found["ours"] == ["compassnav.config"]
    assert found["heavy"] == []
