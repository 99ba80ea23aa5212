"""`compassnav sim render` writes exactly what the server takes: its session.json opens a
session and its rgb.jpg / depth_mm.png / meta.json make a step that the server answers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.serve.app import create_app
from compassnav.serve.config import ServeConfig
from compassnav.serve.images import decode_depth

RES_FACTOR = 8  # 240x135
AUTH = {"Authorization": "Bearer t"}


def _render(out: Path, *args: str):
    return CliRunner().invoke(app, ["sim", "render", "--out", str(out), "--set", f"camera.res_factor={RES_FACTOR}",
                                    *args])


@pytest.mark.parametrize("task", ["objectnav", "iin"])
def test_a_rendered_frame_is_a_step_the_server_answers(tmp_path: Path, task: str) -> None:
    res = _render(tmp_path, "--task", task, "--episode", "1")
    assert res.exit_code == 0, res.output
    session = json.loads((tmp_path / "session.json").read_text())
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert set(meta) == {"pose"} and len(meta["pose"]) == 3
    depth = decode_depth((tmp_path / "depth_mm.png").read_bytes(), (240, 135), 240 * 135)
    assert 0.1 < float(np.median(depth[depth > 0])) < 20.0  # metres of a real house, not zeros
    cfg = ServeConfig.model_validate({"sim": {"camera": {"res_factor": RES_FACTOR}}})
    with TestClient(create_app(cfg, "t")) as client:
        r = client.post("/v1/sessions", json=session, headers=AUTH)
        assert r.status_code == 201, r.text
        sid = r.json()["session_id"]
        files = {"rgb": ("rgb.jpg", (tmp_path / "rgb.jpg").read_bytes(), "image/jpeg"),
                 "depth": ("depth_mm.png", (tmp_path / "depth_mm.png").read_bytes(), "image/png"),
                 "meta": (None, (tmp_path / "meta.json").read_text())}
        step = client.post(f"/v1/sessions/{sid}/step", files=files, headers=AUTH)
        assert step.status_code == 200, step.text
        assert step.json()["candidates"], step.json()


def test_a_pose_is_rendered_where_asked_and_a_bad_one_is_one_line(tmp_path: Path) -> None:
    res = _render(tmp_path / "a")
    assert res.exit_code == 0, res.output
    x, y, yaw = json.loads((tmp_path / "a" / "meta.json").read_text())["pose"]
    res = _render(tmp_path / "b", "--pose", f"{x},{y},{yaw + 1.0}")
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "b" / "meta.json").read_text())["pose"] == pytest.approx([x, y, yaw + 1.0])
    assert (tmp_path / "a" / "rgb.jpg").read_bytes() != (tmp_path / "b" / "rgb.jpg").read_bytes()
    res = _render(tmp_path / "c", "--pose", "1,2")
    assert res.exit_code == 2 and "expected X,Y,YAW" in res.output
