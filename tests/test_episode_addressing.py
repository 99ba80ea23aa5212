"""One episode addressing across the CLI: ``(split, index)`` and an episode id name the same
episode in ``sim episodes``, ``decide``, ``sim-robot``, a server's ``oracle_episode`` (what
``relay --oracle-episode`` sends) and ``eval run``; a wrong ``--set`` root names the root the
command takes. Every command is driven through its public entry point."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.config import load_config
from compassnav.sim.config import SimConfig
from compassnav.sim.episode_files import load_episodes
from compassnav.sim.episodes import (
    EPISODES_PER_SCENE,
    EpisodeRef,
    episode_address,
    sample_objectnav_episodes,
)

runner = CliRunner()
SIM_SMALL = ["camera.width=160", "camera.height=120"]
INDICES = (0, 1, 3)  # scene 0 twice, then the second episode of scene 1
COUNT = max(INDICES) + 1


def _sets(prefix: str = "") -> list[str]:
    return sum((["--set", prefix + s] for s in SIM_SMALL), [])


@pytest.fixture(scope="module")
def set_ids(tmp_path_factory) -> list[str]:
    """``sim episodes``: the ids of episodes 0 .. COUNT-1 of val."""
    out = tmp_path_factory.mktemp("eps") / "eps.json.gz"
    res = runner.invoke(app, ["sim", "episodes", "--split", "val", "--count", str(COUNT), "--out", str(out)])
    assert res.exit_code == 0, res.output
    ids = [e.episode_id for e in load_episodes(out)]
    assert ids[0] in res.output and ids[-1] in res.output  # the command names what it wrote
    return ids


def _decide_id(episode: str, tmp_path: Path) -> str:
    res = runner.invoke(app, ["decide", "--split", "val", "--episode", episode, "--steps", "1", "--json",
                              "--out", str(tmp_path / "d"), *_sets()])
    assert res.exit_code == 0, res.output
    return json.loads(res.output.splitlines()[0])["episode_id"]


def test_the_addressing_is_eval_runs_numbering() -> None:
    from compassnav.eval.config import EvalConfig

    assert EvalConfig().episodes_per_scene == EPISODES_PER_SCENE
    assert [episode_address(u) for u in range(5)] == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0)]
    assert episode_address(7, 3, 2) == (4, 1)


def test_sim_episodes_numbers_episodes_as_eval_run(set_ids: list[str]) -> None:
    scenes = [EpisodeRef.parse(i).scene_id for i in set_ids]
    assert scenes == [f"procedural/val/{u // EPISODES_PER_SCENE:05d}" for u in range(COUNT)]
    assert [EpisodeRef.parse(i).index for i in set_ids] == [u % EPISODES_PER_SCENE for u in range(COUNT)]


def test_eval_run_runs_the_same_episodes_with_and_without_the_file(set_ids: list[str], tmp_path: Path) -> None:
    eps = tmp_path / "eps.json.gz"
    assert runner.invoke(app, ["sim", "episodes", "--split", "val", "--count", str(COUNT), "--out", str(eps)]).exit_code == 0
    common = ["eval", "run", "--split", "val", "--episodes", str(COUNT), "--policy", "forward", "--stop", "never",
              *_sets("sim."), "--set", "rules.max_decisions=1", "--set", "artifacts.video=false",
              "--set", "artifacts.frames=false", "--set", "artifacts.trajectory_map=false"]
    ids = {}
    for name, extra in (("plain", []), ("file", ["--set", f"episodes_file={eps}"])):
        res = runner.invoke(app, [*common, "--out", str(tmp_path / name), *extra])
        assert res.exit_code == 0, res.output
        rows = [json.loads(line) for line in (tmp_path / name / "episodes.jsonl").read_text().splitlines()]
        ids[name] = [r["episode_id"] for r in sorted(rows, key=lambda r: r["index"])]
    assert ids["plain"] == ids["file"] == set_ids


@pytest.mark.parametrize("index", INDICES)
def test_decide_runs_episode_index_and_its_id(index: int, set_ids: list[str], tmp_path: Path) -> None:
    assert _decide_id(str(index), tmp_path) == set_ids[index]
    assert _decide_id(set_ids[index], tmp_path) == set_ids[index]


@pytest.mark.parametrize("index", INDICES)
def test_sim_robot_and_the_servers_oracle_episode_name_the_same_episode(index: int, set_ids: list[str]) -> None:
    from compassnav.serve.config import ServeConfig
    from compassnav.serve.oracle import SimOracle
    from compassnav.serve.sim_base import SimBase

    sim_cfg = load_config(SimConfig, None, SIM_SMALL)
    base = SimBase(sim_cfg, "val", index, 0)  # what `compassnav sim-robot --episode INDEX` drives
    try:
        assert base.episode.episode_id == base.info()["episode_id"] == set_ids[index]
    finally:
        base.close()
    by_id = SimBase(sim_cfg, "val", set_ids[index], 0)
    try:
        assert by_id.episode.episode_id == set_ids[index]
    finally:
        by_id.close()
    oracle = SimOracle(ServeConfig(oracle_sim=True, policy="oracle", sim=sim_cfg))  # `relay --oracle-episode val:INDEX`
    try:
        assert oracle.episode("val", index, "objectnav").episode.episode_id == set_ids[index]
    finally:
        oracle.close()


def test_a_scenes_episodes_do_not_depend_on_how_many_are_sampled() -> None:
    """What lets an id name one episode whatever ``episodes_per_scene`` a run used."""
    from compassnav.sim.procedural.simulator import build_house

    for task_seed in (0, 7):
        house = build_house("procedural/val/00002", SimConfig(), build_mesh=False)
        many = sample_objectnav_episodes("procedural/val/00002", house.navgrid, house.objects, 6, task_seed)
        for n in (1, 3):
            few = sample_objectnav_episodes("procedural/val/00002", house.navgrid, house.objects, n, task_seed)
            assert [e.episode_id for e in few] == [e.episode_id for e in many[:n]]
            assert [e.start for e in few] == [e.start for e in many[:n]]


def test_episode_ids_round_trip_and_bad_ids_are_one_line_errors(tmp_path: Path) -> None:
    ref = EpisodeRef.parse("procedural/val/00003:iin:12:00004")
    assert (ref.scene_id, ref.task, ref.seed, ref.index) == ("procedural/val/00003", "iin", 12, 4)
    assert str(ref) == "procedural/val/00003:iin:12:00004"
    for bad in ("val:3", "procedural/val/00003:pointnav:0:00001", "procedural/val/00003:objectnav:x:1"):
        with pytest.raises(ValueError, match="SCENE:TASK:SEED:INDEX"):
            EpisodeRef.parse(bad)
    res = runner.invoke(app, ["decide", "--episode", "val:3", "--steps", "1", "--out", str(tmp_path / "d"), *_sets()])
    assert res.exit_code == 2 and "SCENE:TASK:SEED:INDEX" in res.output
    res = runner.invoke(app, ["decide", "--episode", "2000", "--steps", "1", "--out", str(tmp_path / "d"), *_sets()])
    assert res.exit_code == 2 and "episode 2000" in res.output and "needs scene 1000" in res.output


@pytest.mark.parametrize(("args", "expected"), [
    (["data", "generate", "--set", "camera.width=320"],
     "unknown key 'camera.width' (this command's --set keys start at the gendata config (GenDataConfig): "
     "try 'sim.camera.width')"),
    (["eval", "run", "--set", "camera.res_factor=4"], "try 'sim.camera.res_factor'"),
    (["sim", "preview", "--set", "camera.widht=3"], "unknown key 'camera.widht' (this command's --set keys start "
     "at the sim config (SimConfig))"),
])
def test_a_wrong_set_root_names_the_root_the_command_takes(args: list[str], expected: str, tmp_path: Path) -> None:
    out = [] if args[0] == "sim-robot" else ["--out", str(tmp_path / "x")]
    res = runner.invoke(app, [*args, *out])
    assert res.exit_code == 2, res.output
    assert expected in res.output.replace("\n", " ")


def test_sim_rooted_commands_take_the_sim_prefix_too(tmp_path: Path) -> None:
    """One spelling everywhere (`--set sim.backend=glb` works for sim preview and decide as
    for data and eval): the sim config has no field named `sim`, so the prefix is unambiguous;
    the value still goes through the same validation."""
    res = runner.invoke(app, ["sim", "preview", "--set", "sim.camera.width=160", "--set", "sim.camera.height=120",
                              "--out", str(tmp_path / "p.png")])
    assert res.exit_code == 0 and (tmp_path / "p.png").is_file(), res.output
    res = runner.invoke(app, ["sim", "preview", "--set", "sim.camera.width=-3", "--out", str(tmp_path / "q.png")])
    assert res.exit_code == 2 and "camera.width" in res.output.replace("\n", " "), res.output
