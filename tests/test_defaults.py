"""Paper values live in config fields, not in signatures.

A scan of the decision, rollout and policy layers fails on any function parameter or
dataclass field whose default is a numeric literal (a number, a negative number, a tuple
holding one): such a default is a second copy of a value that has a config field, or a
value that should get one. Zero (a counter's start, "no margin") and ``float("inf")``
("not known") are neutral, not settings, and pass. Named module constants with a
docstring pass too: they are the documented home of an implementation value. Then the
places that used to keep their own copies read their configs: the explored map's floor
trace, the oracle Stop Agent's success distance, and the exported cluster configs."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

import compassnav
from compassnav.decision import ExploredMap, ExploredMapConfig
from compassnav.decision.geometry import bottom_edge_thetas, free_ranges, trace_rays
from compassnav.policy.base import Prompt
from compassnav.policy.stop import OracleStop, StopInput
from compassnav.sim.types import Camera, CameraIntrinsics, Pose
from compassnav.train.config import ExportSettings
from compassnav.train.export import easyr1_config, llamafactory_config

PACKAGE = Path(compassnav.__file__).parent
SCANNED_LAYERS = ("decision", "rollout", "policy")
ALLOWED = {
    # the overlay's typed style object: a frozen dataclass whose fields *are* the settings
    # (sizes as fractions of the image height, VLMNav's look); nothing else repeats them
    "decision/overlay.py:OverlayStyle.line_width",
    "decision/overlay.py:OverlayStyle.circle_radius",
    "decision/overlay.py:OverlayStyle.rim_width",
    "decision/overlay.py:OverlayStyle.font_scale",
    "decision/overlay.py:OverlayStyle.label_scale",
    "decision/overlay.py:OverlayStyle.edge_margin",
}


def _is_neutral(node: ast.expr) -> bool:
    if isinstance(node, ast.Constant):
        return node.value == 0
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "float"
            and len(node.args) == 1 and isinstance(node.args[0], ast.Constant)
            and str(node.args[0].value).lstrip("+-").lower() in ("inf", "infinity"))


def _numeric(node: ast.expr) -> bool:
    """A numeric literal default that is not neutral (bools are not numbers here)."""
    if _is_neutral(node):
        return False
    if isinstance(node, ast.Constant):
        return isinstance(node.value, (int, float)) and not isinstance(node.value, bool)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        return _numeric(node.operand)
    if isinstance(node, (ast.Tuple, ast.List)):
        return any(_numeric(e) for e in node.elts)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("float", "int"):
        return any(_numeric(a) or (isinstance(a, ast.Constant) and isinstance(a.value, str)) for a in node.args)
    return False


def literal_defaults(path: Path, root: Path = PACKAGE) -> list[str]:
    """``file:function(param=value)`` and ``file:Class.field = value`` for every numeric
    literal default of a function parameter or a class-body annotated field."""
    rel = path.relative_to(root).as_posix()
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults, strict=True))
            pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults, strict=True) if d is not None]
            name = getattr(node, "name", "<lambda>")
            found += [f"{rel}:{name}({arg.arg}={ast.unparse(d)})" for arg, d in pairs if _numeric(d)]
        elif isinstance(node, ast.ClassDef):
            found += [f"{rel}:{node.name}.{ast.unparse(s.target)}" for s in node.body
                      if isinstance(s, ast.AnnAssign) and s.value is not None and _numeric(s.value)]
    return found


def test_the_scan_catches_a_leak_and_passes_the_neutral(tmp_path: Path) -> None:
    src = tmp_path / "leaky.py"
    src.write_text(
        "from dataclasses import dataclass\n"
        "LIMIT = 3.0\n"
        "def f(a, window=4, *, tol=-0.2, size=(56, 56), n=0, far=float('inf'), on=True, cap=LIMIT):\n"
        "    return a\n"
        "@dataclass\n"
        "class S:\n"
        "    success_distance: float = 1.0\n"
        "    moved: float = 0.0\n"
        "    budget: float = float('500')\n"
    )
    assert literal_defaults(src, tmp_path) == [
        "leaky.py:f(window=4)", "leaky.py:f(tol=-0.2)", "leaky.py:f(size=(56, 56))",
        "leaky.py:S.success_distance", "leaky.py:S.budget",
    ]


def test_no_paper_value_hides_in_a_signature_of_decision_rollout_or_policy() -> None:
    leaks = [hit for layer in SCANNED_LAYERS for path in sorted((PACKAGE / layer).rglob("*.py"))
             for hit in literal_defaults(path) if hit not in ALLOWED]
    assert leaks == []


def test_the_allow_list_names_only_what_is_still_there() -> None:
    present = {hit for layer in SCANNED_LAYERS for path in sorted((PACKAGE / layer).rglob("*.py"))
               for hit in literal_defaults(path)}
    assert ALLOWED <= present


# -- the former copies read their configs -----------------------------------------------------
H_CAM = 0.88


def _holey_floor(k: CameraIntrinsics, holes: float, seed: int) -> np.ndarray:
    """z-depth of an open floor seen by a level camera, with a share of pixels lost."""
    down = (np.arange(k.height) + 0.5 - k.cy) / k.fy
    with np.errstate(divide="ignore"):
        z = np.where(down > 0, H_CAM / down, 0.0)
    depth = np.repeat(z[:, None], k.width, axis=1).astype(np.float32)
    depth[np.random.default_rng(seed).random(depth.shape) < holes] = 0.0
    return depth


def test_the_explored_map_traces_floor_with_its_own_window_rule() -> None:
    k = CameraIntrinsics(160, 120, math.radians(79.0))
    cam, pose = Camera(k, H_CAM), Pose(0.0, 0.0, 0.0)
    depth = _holey_floor(k, 0.05, seed=1)
    strict = ExploredMapConfig(window=1, min_navigable=1)  # every hole stops a ray
    areas = {}
    for name, cfg in (("default", ExploredMapConfig()), ("strict", strict)):
        emap = ExploredMap.around(pose, 8.0, cfg)
        emap.update(depth, cam, pose)
        ref = ExploredMap.around(pose, 8.0, cfg)
        cols = np.unique(np.linspace(0, k.width - 1, cfg.num_columns).round().astype(np.int64))
        thetas = bottom_edge_thetas(cam, cols)
        ranges = free_ranges(depth, cam, trace_rays(cam, thetas), cfg.height_tolerance, cfg.window, cfg.min_navigable)
        ref.mark_fan(pose, thetas, ranges.free)
        np.testing.assert_array_equal(emap.explored, ref.explored)
        areas[name] = emap.explored_area
    assert 0.0 < areas["strict"] < 0.95 * areas["default"]  # measured: 2.32 vs 2.67 m^2
    with pytest.raises(ValueError, match="min_navigable"):
        ExploredMapConfig(window=2, min_navigable=3)


def test_the_oracle_stop_needs_the_simulators_success_distance() -> None:
    mask = np.full((4, 4), 5, np.int32)
    base = dict(image=np.zeros((4, 4, 3), np.uint8), prompt=Prompt("s", "u"), instance=mask, goal_object_ids=(5,),
                goal_distance=1.2)
    with pytest.raises(ValueError, match="success distance"):
        OracleStop().ask(StopInput(**base))
    assert not OracleStop().ask(StopInput(success_distance=1.0, **base)).stop
    assert OracleStop().ask(StopInput(success_distance=1.5, **base)).stop


def test_exported_cluster_configs_read_the_recipe() -> None:
    s = ExportSettings.model_validate({"rft": {"max_completion_length": 1000, "num_train_epochs": 4,
                                               "per_device_train_batch_size": 5, "warmup_ratio": 0.1,
                                               "reward": {"kind": "binary"}},
                                       "sft": {"per_device_train_batch_size": 4, "gradient_accumulation_steps": 4,
                                               "num_train_epochs": 2.0}})
    e = easyr1_config(s, "data", "tpl")
    assert (e["data"]["max_response_length"], e["trainer"]["total_epochs"]) == (1000, 4)
    assert e["worker"]["actor"]["micro_batch_size_per_device_for_update"] == 5
    assert e["worker"]["actor"]["optim"]["lr_warmup_ratio"] == 0.1
    assert e["worker"]["reward"]["reward_function_kwargs"]["kind"] == "binary"
    lf = llamafactory_config(s, "data", "ds.json")
    assert (lf["per_device_train_batch_size"], lf["gradient_accumulation_steps"], lf["num_train_epochs"]) == (4, 4, 2.0)
    d = easyr1_config(ExportSettings(), "data", "tpl")  # the paper's recipe: response budget 2,024, 15 epochs
    assert (d["data"]["max_response_length"], d["trainer"]["total_epochs"]) == (2024, 15)
    with pytest.raises(ValueError, match="whole epochs"):
        ExportSettings.model_validate({"rft": {"num_train_epochs": 2.5}})
