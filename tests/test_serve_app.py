"""The navigation server through its HTTP API, with frames rendered by the embedded
simulator: a step returns the shared decision layer's candidates and Algorithm 1's
primitives; beside a simulator, a session driven by the server's answers replays the
evaluation's oracle episode decision for decision and stops at the goal; a real uvicorn
process serves the same API."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from compassnav.config import load_config
from compassnav.decision.apm import perceive
from compassnav.decision.controller import translate
from compassnav.decision.explore_map import ExploredMap
from compassnav.eval.config import EvalConfig
from compassnav.eval.run import run_eval
from compassnav.rollout.runner import EpisodeRunner
from compassnav.serve.app import create_app
from compassnav.serve.config import ServeConfig
from compassnav.serve.images import encode_depth, encode_rgb
from compassnav.serve.schema import goal_from_instruction
from compassnav.sim import SimConfig, make_simulator
from compassnav.sim.episodes import split_episode
from compassnav.sim.types import Observation, Pose, PrimitiveAction

SMALL_CAMERA = {"width": 160, "height": 120}
SRC = Path(__file__).resolve().parents[1] / "src"


def serve_cfg(**extra) -> ServeConfig:
    return ServeConfig.model_validate({"sim": {"camera": SMALL_CAMERA}, **extra})


def step_files(obs: Observation, return_image: bool = False) -> dict:
    return {"rgb": ("rgb.png", encode_rgb(obs.rgb, "PNG"), "image/png"),
            "depth": ("depth.png", encode_depth(obs.depth), "image/png"),
            "meta": (None, json.dumps({"pose": obs.pose.to_list(), "return_image": return_image}))}


@pytest.fixture(scope="module")
def world():
    cfg = serve_cfg()
    sim = make_simulator(cfg.sim)
    ep = split_episode(sim, "val", 0, "objectnav", 0, cfg.sim.episodes)
    yield cfg, sim, ep
    sim.close()


def test_goal_from_instruction() -> None:
    assert goal_from_instruction("find the chair") == "chair"
    assert goal_from_instruction("Please go to a potted plant.") == "potted plant"
    assert goal_from_instruction("tv_monitor") == "tv_monitor"
    with pytest.raises(ValueError, match="no goal"):
        goal_from_instruction("find the ")


def test_a_step_is_the_decision_layers_answer(world) -> None:
    cfg, sim, ep = world
    obs = sim.reset_to(ep.scene_id, ep.start)
    with TestClient(create_app(cfg)) as c:
        r = c.post("/v1/sessions", json={"instruction": "find the chair", "camera": SMALL_CAMERA})
        assert r.status_code == 201, r.text
        s = r.json()
        assert s["goal"] == "chair" and s["camera"]["hfov_deg"] == 131.0 and s["camera"]["pitch"] == -0.45
        assert s["agent"] == {"turn_deg": 30.0, "forward_step": 0.25, "radius": 0.17, "max_move_m": 1.75}
        r = c.post(f"/v1/sessions/{s['session_id']}/step", files=step_files(obs, return_image=True))
        assert r.status_code == 200, r.text
        d = r.json()
    # the same perception on the same frame, done by hand
    explored = ExploredMap.around(obs.pose, cfg.limits.explored_map_size_m, cfg.explored_map)
    depth = np.round(obs.depth * 1000.0).astype(np.float32) / np.float32(1000.0)  # the wire's millimetres
    cands = perceive(depth, sim.camera, obs.pose, explored, cfg.apm.for_agent(cfg.sim.agent.radius))
    assert [c["id"] for c in d["candidates"]] == [c.id for c in cands]  # action 0 is offered at the start
    assert [c["r"] for c in d["candidates"]] == pytest.approx([c.r for c in cands])
    assert [c["theta"] for c in d["candidates"]] == pytest.approx([c.theta for c in cands])
    forward = min((abs(c.theta), c.id) for c in cands)[1]  # the forward policy
    assert d["candidate_id"] == forward and d["response"] == f"<answer>{forward}</answer>" and not d["stop"]
    chosen = next(c for c in cands if c.id == forward)
    assert d["primitives"] == [p.name.lower() for p in translate(chosen.action)]
    assert d["step"] == 0 and not d["invalid"] and d["image_png"]


def test_bad_sessions_are_refused_naming_the_field(world) -> None:
    cfg, _, _ = world
    with TestClient(create_app(cfg)) as c:
        for body, needle in [({"camera": SMALL_CAMERA}, "goal"),
                             ({"goal": "chair", "camera": {"pitch": 1.2}}, "floor"),
                             ({"goal": "chair", "colour": "red"}, "colour"),
                             ({"task": "iin", "goal": "chair"}, "goal_image"),
                             ({"goal": "chair", "oracle_episode": {"split": "val", "index": 0}}, "oracle_sim")]:
            r = c.post("/v1/sessions", json=body)
            assert r.status_code == 422 and needle in r.json()["error"]["message"], (body, r.text)


def _drive(client: TestClient, robot, ep, sid: str, max_decisions: int = 60) -> list[dict]:
    """The robot side of the loop on a discrete simulator: frame -> server -> primitives."""
    obs = robot.reset_to(ep.scene_id, ep.start)
    replies = []
    for _ in range(max_decisions):
        r = client.post(f"/v1/sessions/{sid}/step", files=step_files(obs))
        assert r.status_code == 200, r.text
        d = r.json()
        replies.append({**d, "pose": obs.pose.to_list()})
        if d["stop"]:
            break
        for name in d["primitives"]:
            robot.step(PrimitiveAction[name.upper()])
        obs = robot.observe()
    return replies


@pytest.mark.slow
def test_an_oracle_session_replays_the_evaluation_episode(world, tmp_path: Path) -> None:
    cfg, robot, ep = world
    ev = load_config(EvalConfig, None, [f"sim.camera.width={SMALL_CAMERA['width']}",
                                        f"sim.camera.height={SMALL_CAMERA['height']}", "episodes_per_scene=1",
                                        "artifacts.frames=false", "artifacts.video=false",
                                        "artifacts.trajectory_map=false", "artifacts.explored_map=false"])
    res = run_eval(ev, 1, tmp_path / "eval", progress=False)
    assert res["overall"]["sr"] == 1.0
    steps = [json.loads(x) for x in (tmp_path / "eval/episodes/00000/steps.jsonl").read_text().splitlines()]
    server = serve_cfg(policy="oracle", stop="oracle", oracle_sim=True)
    with TestClient(create_app(server)) as c:
        r = c.post("/v1/sessions", json={"oracle_episode": {"split": "val", "index": 0}})
        assert r.status_code == 201, r.text
        assert r.json()["goal"] == ep.goal_category
        replies = _drive(c, robot, ep, r.json()["session_id"])
    assert replies[-1]["stop"]
    assert [d["candidate_id"] for d in replies] == [s["chosen_id"] for s in steps]
    for d, s in zip(replies, steps, strict=True):
        assert d["pose"] == pytest.approx(s["pose"], abs=1e-3)
    final = Pose(*replies[-1]["pose"])
    assert EpisodeRunner(robot).oracle(ep).goal_distance(final) < robot.success_distance


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_compassnav_serve_answers_over_real_http(world) -> None:
    _, sim, ep = world
    port, token = _free_port(), "t0ken"
    env = {**os.environ, "PYTHONPATH": str(SRC), "COMPASSNAV_TOKEN": token}
    proc = subprocess.Popen([sys.executable, "-m", "compassnav.cli.main", "serve", "--port", str(port),
                             "--log-level", "warning"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{base}/healthz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "server did not come up"
            time.sleep(0.2)
        auth = {"Authorization": f"Bearer {token}"}
        assert httpx.post(f"{base}/v1/sessions", json={"goal": "chair"}).status_code == 401
        r = httpx.post(f"{base}/v1/sessions", json={"goal": "chair", "camera": SMALL_CAMERA}, headers=auth)
        assert r.status_code == 201, r.text
        sid = r.json()["session_id"]
        obs = sim.reset_to(ep.scene_id, ep.start)
        r = httpx.post(f"{base}/v1/sessions/{sid}/step", files=step_files(obs), headers=auth, timeout=30)
        assert r.status_code == 200 and r.json()["primitives"], r.text
        metrics = httpx.get(f"{base}/metrics", headers=auth).text
        assert 'compassnav_requests_total{route="/v1/sessions/{session_id}/step",status="200"} 1.0' in metrics
        assert 'compassnav_model_latency_seconds_count{agent="policy"} 1.0' in metrics
        assert httpx.delete(f"{base}/v1/sessions/{sid}", headers=auth).status_code == 204
    finally:
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=30)
    err = proc.stderr.read().decode()
    assert code == 128 + signal.SIGTERM and "Traceback" not in err, err  # a graceful stop, the shell's usual code


def test_a_public_bind_needs_a_token() -> None:
    env = {k: v for k, v in os.environ.items() if k != "COMPASSNAV_TOKEN"}
    env["PYTHONPATH"] = str(SRC)
    out = subprocess.run([sys.executable, "-m", "compassnav.cli.main", "serve", "--host", "0.0.0.0"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and "without a token" in out.stderr and "Traceback" not in out.stderr


def test_serve_config_defaults_are_the_papers() -> None:
    cfg = ServeConfig()
    assert cfg.rules.turn_around_cooldown == 3 and cfg.rules.default_move_m == 0.2
    assert cfg.sim == SimConfig()  # the compassnav profile: 1920x1080, 131 deg, 1.5 m, pitch -0.45
    assert cfg.sim.camera.width == 1920 and cfg.sim.camera.hfov_deg == 131.0
    with pytest.raises(ValueError, match="oracle"):
        create_app(ServeConfig(policy="oracle"))  # a real robot has no ground truth


@pytest.mark.slow
def test_a_local_checkpoint_serves_the_policy_and_the_stop_agent(tmp_path: Path) -> None:
    import compassnav.train.tiny as tiny

    ckpt = tiny.build_tiny_model(tmp_path / "model", seed=0)
    camera = {"width": 96, "height": 72}
    cfg = ServeConfig.model_validate({"sim": {"camera": camera}, "policy": f"local:{ckpt}", "stop": f"local:{ckpt}",
                                      "local": {"path": str(ckpt), "max_new_tokens": 24}})
    sim = make_simulator(cfg.sim)
    ep = split_episode(sim, "val", 0, "objectnav", 0, cfg.sim.episodes)
    obs = sim.reset_to(ep.scene_id, ep.start)
    app = create_app(cfg)
    with TestClient(app) as c:
        sids = [c.post("/v1/sessions", json={"goal": "chair"}).json()["session_id"] for _ in range(2)]
        for sid in sids:
            r = c.post(f"/v1/sessions/{sid}/step", files=step_files(obs))
            assert r.status_code == 200, r.text
            d = r.json()
            offered = [k["id"] for k in d["candidates"]]
            assert d["candidate_id"] in [*offered, -3] and d["invalid"] == (d["candidate_id"] == -3)
            assert d["stop_response"] is not None and not d["stop"]  # a first "stop" gives the default arrows
        metrics = c.get("/metrics").text
    assert 'compassnav_model_latency_seconds_count{agent="stop"} 2.0' in metrics
    sim.close()


def test_an_oracle_session_refuses_a_goal_that_is_not_the_episodes(world) -> None:
    """"find the toilet" on an episode whose goal is the TV drove to the TV and reported success."""
    _, _, ep = world
    other = next(c for c in ("chair", "toilet", "tv_monitor", "bed") if c != ep.goal_category)
    server = serve_cfg(policy="oracle", stop="oracle", oracle_sim=True)
    with TestClient(create_app(server)) as c:
        episode = {"split": "val", "index": 0}
        r = c.post("/v1/sessions", json={"instruction": f"find the {other.replace('_', ' ')}", "oracle_episode": episode})
        assert r.status_code == 422 and f"not this oracle episode's goal ({ep.goal_category!r})" in r.text, r.text
        r = c.post("/v1/sessions", json={"goal": other, "oracle_episode": episode})
        assert r.status_code == 422, r.text
        said = ep.goal_category.replace("_", " ")
        r = c.post("/v1/sessions", json={"instruction": f"find the {said}", "oracle_episode": episode})
        assert r.status_code == 201 and r.json()["goal"] == ep.goal_category, r.text


def test_a_session_offers_the_longest_move_it_commands() -> None:
    with TestClient(create_app(serve_cfg())) as c:
        r = c.post("/v1/sessions", json={"goal": "chair"})
    assert r.status_code == 201, r.text
    assert r.json()["agent"]["max_move_m"] == pytest.approx(1.75)  # r_max 1.7 m on the 0.25 m grid
    assert r.json()["episode_id"] is None  # no simulator episode behind a robot's session


def test_an_oracle_session_names_its_episode_and_takes_an_id(world) -> None:
    _, _, ep = world
    server = serve_cfg(policy="oracle", stop="oracle", oracle_sim=True)
    with TestClient(create_app(server)) as c:
        by_index = c.post("/v1/sessions", json={"oracle_episode": {"split": "val", "index": 0}})
        assert by_index.status_code == 201 and by_index.json()["episode_id"] == ep.episode_id, by_index.text
        by_id = c.post("/v1/sessions", json={"oracle_episode": {"id": ep.episode_id}})
        assert by_id.status_code == 201 and by_id.json()["episode_id"] == ep.episode_id, by_id.text
        other_task = ep.episode_id.replace(":objectnav:", ":iin:")
        r = c.post("/v1/sessions", json={"oracle_episode": {"id": other_task}})
        assert r.status_code == 422 and "iin episode" in r.text, r.text
        r = c.post("/v1/sessions", json={"oracle_episode": {"id": "no-such-episode"}})
        assert r.status_code == 422 and "oracle_episode" in r.text, r.text
