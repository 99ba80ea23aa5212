"""The layering the README promises, checked on the source: decision/ and data/ never
reach into a simulator backend, and importing the core pulls in no heavy optional stack."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import compassnav

PACKAGE = Path(compassnav.__file__).parent
BACKEND_NEUTRAL_LAYERS = ("decision", "data")
BACKEND_PREFIX = "compassnav.sim.procedural"
HEAVY_OPTIONAL = ("torch", "ray", "transformers", "datasets", "matplotlib")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def test_decision_and_data_use_only_the_backend_neutral_simulator() -> None:
    offenders = {
        str(path.relative_to(PACKAGE)): sorted(m for m in _imports(path) if m.startswith(BACKEND_PREFIX))
        for layer in BACKEND_NEUTRAL_LAYERS
        for path in (PACKAGE / layer).rglob("*.py")
    }
    assert {k: v for k, v in offenders.items() if v} == {}


def test_importing_the_core_and_the_cli_loads_no_heavy_optional_stack() -> None:
    code = (
        "import sys\n"
        "import compassnav.sim, compassnav.decision, compassnav.reward, compassnav.data.gendata, compassnav.cli.main\n"
        f"print(','.join(m for m in {HEAVY_OPTIONAL!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
