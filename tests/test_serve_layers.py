"""The serve layer's import boundaries: only serve/ros/ imports rclpy, and serve/ imports
nothing of eval/, data/ or train/ (docs/architecture.md, "Layers": serve -> policy)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import compassnav

SERVE = Path(compassnav.__file__).parent / "serve"
FORBIDDEN = ("compassnav.eval", "compassnav.data", "compassnav.train")


def test_nothing_outside_serve_ros_imports_rclpy_when_imported() -> None:
    code = ("import sys\n"
            "import compassnav.cli.main, compassnav.serve.relay, compassnav.serve.http_robot, "
            "compassnav.serve.http_sim_robot, compassnav.serve.relay_config\n"
            "print(','.join(m for m in ('rclpy', 'sensor_msgs', 'geometry_msgs') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_serve_imports_no_upper_layer() -> None:
    offenders = {}
    for path in SERVE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        names = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        bad = sorted(m for m in names if m.startswith(FORBIDDEN))
        if bad:
            offenders[str(path.relative_to(SERVE))] = bad
    assert offenders == {}
