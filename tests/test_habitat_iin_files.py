"""habitat-lab's Instance-Image-Goal episode files load as compassnav episodes (issue 20, item 3).

The files are built by hand in habitat-lab's exact layout, the keys as its attrs classes
declare them (facebookresearch/habitat-lab):

* ``habitat-lab/habitat/datasets/image_nav/instance_image_nav_dataset.py``
  (``InstanceImageNavDatasetV1``, ``InstanceImageNav-v1``): the top level
  ``{"episodes": [...], "goals": {goal_key: InstanceImageGoal}}``;
* ``habitat-lab/habitat/tasks/nav/instance_image_nav_task.py``: ``InstanceImageGoalNavEpisode``
  (goal_object_id, goal_image_id, object_category; ``goal_key``), ``InstanceImageGoal``
  (image_goals, object_surface_area), ``InstanceImageParameters`` (position, rotation, hfov,
  image_dimensions, frame_coverage, object_coverage);
* ``habitat-lab/habitat/tasks/nav/object_nav_task.py``: ``ObjectGoal`` (object_id, object_name,
  object_name_id, object_category, room_id, room_name, view_points), ``ObjectViewLocation``
  (agent_state, iou);
* ``habitat-lab/habitat/tasks/nav/nav.py`` and ``habitat-lab/habitat/core/dataset.py``: the
  navigation episode's fields (episode_id, scene_id, scene_dataset_config,
  additional_obj_config_paths, start_position, start_rotation, info, goals, start_room,
  shortest_paths) and ``NavigationGoal`` (position, radius).

Positions are habitat's y-up ``[x, height, z]``, compassnav's ground point is ``(x, -z)``;
rotations are ``[qx, qy, qz, qw]``.
"""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.sim.config import SimConfig
from compassnav.sim.episode_files import (
    EpisodeFileError,
    adopt_episode,
    episodes_for_backend,
    load_episodes,
)
from compassnav.sim.episodes import facing_yaw
from compassnav.sim.factory import make_simulator
from compassnav.sim.frames import to_habitat_position, yaw_to_habitat_rotation
from compassnav.sim.habitat_export import export_scenes
from compassnav.sim.iin_episode_files import instance_goal_key

CFG = {"camera": {"res_factor": 8}, "renderer": "ray"}
CAMERA_HEIGHT_M = 1.31  # any: compassnav drops the goal camera's height
CAMERA_PITCH_RAD = math.radians(-20.0)  # a goal camera looking down: its heading must survive
HFOV_DEG, IMAGE_PX = 90, 512  # habitat's camera; compassnav renders with its own
START_GEODESIC_M = (2.0, 6.0)  # the glb episode's start: a short walk, more than a success away


def quaternion(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    """``[qx, qy, qz, qw]`` of a rotation by ``angle`` about unit ``axis``."""
    return np.array([*(math.sin(angle / 2.0) * np.array(axis)), math.cos(angle / 2.0)])


def compose(a: np.ndarray, b: np.ndarray) -> list[float]:
    """The Hamilton product ``a * b`` (``b`` first, then ``a``), both ``[qx, qy, qz, qw]``."""
    (ax, ay, az, aw), (bx, by, bz, bw) = a, b
    return [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz]


def image_goal(position: list[float], rotation: list[float]) -> dict:
    """One ``InstanceImageParameters``: a camera pose in the world."""
    return {"position": position, "rotation": rotation, "hfov": HFOV_DEG, "image_dimensions": [IMAGE_PX, IMAGE_PX],
            "frame_coverage": 0.3, "object_coverage": 0.8}


def instance_goal(object_id: int, category: str, position: list[float], view_points: list[list[float]],
                  image_goals: list[dict]) -> dict:
    """One ``InstanceImageGoal`` (``ObjectGoal`` fields + ``image_goals``, ``object_surface_area``)."""
    return {"position": position, "radius": None, "object_id": object_id, "object_name": f"{category}_{object_id}",
            "object_name_id": None, "object_category": category, "room_id": None, "room_name": None,
            "view_points": [{"agent_state": {"position": p, "rotation": [0.0, 0.0, 0.0, 1.0]}, "iou": None}
                            for p in view_points],
            "image_goals": image_goals, "object_surface_area": 0.5}


def iin_episode(episode_id: str, scene_id: str, start_position: list[float], start_rotation: list[float],
                goal_object_id: object, goal_image_id: int, category: str | None, geodesic: float) -> dict:
    """One ``InstanceImageGoalNavEpisode`` (``goals`` empty: habitat-lab fills it from ``goals``)."""
    return {"episode_id": episode_id, "scene_id": scene_id, "scene_dataset_config": "default",
            "additional_obj_config_paths": [], "start_position": start_position, "start_rotation": start_rotation,
            "info": {"geodesic_distance": geodesic, "euclidean_distance": geodesic / 2.0,
                     "closest_goal_object_id": goal_object_id},
            "goals": [], "start_room": None, "shortest_paths": None,
            "goal_object_id": goal_object_id, "goal_image_id": goal_image_id, "object_category": category}


def write(path: Path, doc: dict) -> Path:
    with gzip.open(path, "wt", encoding="utf-8") as f:
        json.dump(doc, f)
    return path


HM3D_SCENE = "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
LOOKS_DOWN_PLUS_X = compose(quaternion((0, 1, 0), -math.pi / 2), quaternion((1, 0, 0), CAMERA_PITCH_RAD))


def hm3d_doc() -> dict:
    """Two episodes of an HM3D-like scene: a plant (object 12, its second goal image) and a
    tv_monitor (object 7, its id an integer and no category on the episode)."""
    plant = instance_goal(12, "plant", [3.0, 0.5, -4.0], [[2.0, 0.08, -3.0], [2.5, 0.08, 1.0]],
                          [image_goal([9.0, 1.3, 9.0], [0.0, 0.0, 0.0, 1.0]),
                           image_goal([4.0, CAMERA_HEIGHT_M, -5.0], LOOKS_DOWN_PLUS_X)])
    tv = instance_goal(7, "tv_monitor", [0.0, 1.0, 0.0], [[0.5, 0.08, 0.5]],
                       [image_goal([0.5, CAMERA_HEIGHT_M, 0.5], [0.0, 0.0, 0.0, 1.0])])
    return {
        "episodes": [
            iin_episode("0", HM3D_SCENE, [1.5, 0.08, -2.0], [0.0, 0.0, 0.0, 1.0], "12", 1, "plant", 4.5),
            iin_episode("1", HM3D_SCENE, [1.0, 0.08, 1.0], quaternion((0, 1, 0), math.pi / 2).tolist(), 7, 0,
                        None, 2.0),
        ],
        "goals": {"TEEsavR23oF_12": plant, "TEEsavR23oF_7": tv},
    }


def test_goal_key_is_habitat_labs() -> None:
    assert instance_goal_key(HM3D_SCENE, "12") == "TEEsavR23oF_12"
    assert instance_goal_key("ds/val/00000-x/x.glb", 3) == "x_3"


def test_hm3d_layout_loads_as_iin_episodes(tmp_path) -> None:
    plant, tv = load_episodes(write(tmp_path / "iin.json.gz", hm3d_doc()))
    assert (plant.task, tv.task) == ("iin", "iin")
    assert (plant.episode_id, plant.scene_id) == ("0", HM3D_SCENE)
    assert (plant.goal_category, tv.goal_category) == ("potted_plant", "tv_monitor")  # habitat's "plant" mapped
    assert (plant.goal_object_ids, tv.goal_object_ids) == ((12,), (7,))
    # y-up [x, h, z] -> z-up (x, -z); habitat's agent faces -z: identity is our yaw pi/2
    assert (plant.start.x, plant.start.y) == pytest.approx((1.5, 2.0))
    assert plant.start.yaw == pytest.approx(math.pi / 2)
    assert math.cos(tv.start.yaw) == pytest.approx(-1.0)  # a quarter turn left of -z faces -x: yaw +-pi
    np.testing.assert_allclose(plant.goal_view_points, [[2.0, 3.0], [2.5, -1.0]])
    np.testing.assert_allclose(tv.goal_view_points, [[0.5, -0.5]])
    image = plant.goal_image_pose  # image_goals[1], looking along +x and 20 degrees down
    assert (image.x, image.y, image.yaw) == pytest.approx((4.0, 5.0, 0.0))
    assert (plant.geodesic_distance, plant.euclidean_distance) == (4.5, 2.25)


def test_bad_files_are_one_line_naming_file_and_episode(tmp_path) -> None:
    def broken(damage) -> dict:
        doc = hm3d_doc()
        damage(doc)
        return doc

    cases = {
        "nokey": (lambda d: d["goals"].pop("TEEsavR23oF_7"), r"index 1\): no 'goals' entry 'TEEsavR23oF_7'"),
        "range": (lambda d: d["episodes"][0].update(goal_image_id=2),
                  r"index 0\): goal_image_id 2 is out of range: goals\['TEEsavR23oF_12'\] has 2 image_goals"),
        "negative": (lambda d: d["episodes"][1].update(goal_image_id=-1), r"index 1\): goal_image_id -1 is out"),
        "null": (lambda d: d["episodes"][1].update(goal_object_id=None), r"index 1\): 'goal_object_id' is null"),
        "nofield": (lambda d: d["episodes"][0].pop("goal_image_id"), r"index 0\): missing key 'goal_image_id'"),
        "notlist": (lambda d: d["episodes"].__setitem__(1, [1, 2]),
                    r"episode at index 1: the episode must be a JSON object, got list"),
        "camera": (lambda d: d["goals"]["TEEsavR23oF_12"]["image_goals"][1].pop("rotation"),
                   r"index 0\): missing key 'rotation'"),
        "views": (lambda d: d["goals"]["TEEsavR23oF_7"].update(view_points=[]), r"index 1\): .* has no view_points"),
        "category": (lambda d: d["episodes"][0].update(object_category="lamp"), r"unknown object category 'lamp'"),
        "swapped": (lambda d: d["goals"].update(TEEsavR23oF_7=d["goals"]["TEEsavR23oF_12"]),
                    r"is object 12, not goal_object_id 7"),
        "both": (lambda d: d.update(goals_by_category={}), r"both 'goals' \(InstanceImageNav\) and 'goals_by_category'"),
        "goals": (lambda d: d.update(goals=[]), r"'goals' is not a mapping"),
    }
    for name, (damage, message) in cases.items():
        with pytest.raises(EpisodeFileError, match=rf"{name}\.json\.gz.*{message}"):
            load_episodes(write(tmp_path / f"{name}.json.gz", broken(damage)))


@pytest.fixture(scope="module")
def glb_episode(tmp_path_factory) -> tuple[Path, Path, dict]:
    """An exported val house, its scene id as habitat names it, and an IIN file of one episode
    (a potted plant of the glb scene, "plant" in habitat's files, a start a short walk away, the goal image taken from
    its farthest view point looking at it, down); returns (scene dir, file, expected)."""
    root = tmp_path_factory.mktemp("iin")
    scene_dir = root / "ds"
    export_scenes(scene_dir, "val", 1, SimConfig(**CFG), episodes_per_scene=0)
    (folder,) = (scene_dir / "val").iterdir()
    (glb,) = (p for p in folder.glob("*.glb") if not p.name.endswith(".semantic.glb"))
    scene_id = f"{scene_dir.name}/val/{folder.name}/{glb.name}"
    sim = make_simulator(SimConfig(**CFG, backend="glb", scene_dir=str(scene_dir)))
    try:
        sim.load_scene(sim.scenes("val")[0])
        obj = next(o for o in sim.objects if o.category == "potted_plant" and len(o.view_points))
        vps = np.asarray(obj.view_points, dtype=np.float64).reshape(-1, 2)
        free = sim.navgrid.free_points()
        geo = sim.geodesic_distance(free, vps)
        start = free[np.flatnonzero((geo > START_GEODESIC_M[0]) & (geo < START_GEODESIC_M[1]))[0]]
        geodesic = float(sim.geodesic_distance(start[None], vps)[0])
    finally:
        sim.close()
    far = vps[int(np.argmax(np.hypot(*(vps - obj.position).T)))]
    yaw = facing_yaw(far, obj.position)
    camera = compose(np.array(yaw_to_habitat_rotation(yaw)), quaternion((1, 0, 0), CAMERA_PITCH_RAD))
    goal = instance_goal(int(obj.id), "plant", to_habitat_position(obj.position, float(obj.center[2])),
                         [to_habitat_position(vp) for vp in vps],
                         [image_goal(to_habitat_position(far, CAMERA_HEIGHT_M), camera)])
    episode = iin_episode("7", scene_id, to_habitat_position(start), yaw_to_habitat_rotation(0.0), str(obj.id), 0,
                          "plant", geodesic)
    path = write(root / "iin.json.gz", {"episodes": [episode], "goals": {instance_goal_key(scene_id, obj.id): goal}})
    return scene_dir, path, {"object": int(obj.id), "start": start, "image": (*far, yaw), "view_points": vps,
                             "geodesic": geodesic}


def test_the_glb_backend_runs_an_exported_scenes_iin_file(glb_episode) -> None:
    """What ``eval run`` does with ``episodes_file``: load, name the scenes as the backend
    does, adopt each episode onto the mesh's floor."""
    scene_dir, path, want = glb_episode
    sim_cfg = SimConfig(**CFG, backend="glb", scene_dir=str(scene_dir))
    (ep,) = episodes_for_backend(load_episodes(path), sim_cfg)
    assert ep.scene_id == "glb/val/00000-procedural-val-00000"
    sim = make_simulator(sim_cfg)
    try:
        adopted = adopt_episode(sim, ep)
    finally:
        sim.close()
    assert adopted == ep  # the start is on the floor: nothing moved
    assert (ep.task, ep.goal_category, ep.goal_object_ids) == ("iin", "potted_plant", (want["object"],))
    assert (ep.start.x, ep.start.y) == pytest.approx(tuple(want["start"]))
    image = ep.goal_image_pose
    assert (image.x, image.y, image.yaw) == pytest.approx(want["image"])
    np.testing.assert_allclose(ep.goal_view_points, want["view_points"], atol=1e-12)


def test_eval_run_on_the_glb_scene_with_the_iin_file(glb_episode, tmp_path) -> None:
    """``eval run --set episodes_file=F`` runs the file's episode (the oracle succeeds), and a
    goal image id past the goal's list is one line naming the file and episode, no traceback."""
    scene_dir, path, want = glb_episode
    sets = ["--set", "sim.backend=glb", "--set", f"sim.scene_dir={scene_dir}", "--set", "sim.camera.res_factor=8",
            "--set", f"episodes_file={path}"]
    res = CliRunner().invoke(app, ["eval", "run", "--policy", "oracle", "--episodes", "1", "--out",
                                   str(tmp_path / "e"), "--no-progress", *sets])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "e" / "results.json").read_text())["overall"]["sr"] == 1.0
    (row,) = [json.loads(line) for line in (tmp_path / "e" / "episodes.jsonl").read_text().splitlines()]
    assert (row["episode_id"], row["task"], row["category"], row["outcome"]) == ("7", "iin", "potted_plant", "success")
    assert row["geodesic_distance"] == pytest.approx(want["geodesic"], abs=1e-4)
    assert 0.0 < row["spl"] <= 1.0
    doc = json.loads(gzip.decompress(path.read_bytes()))
    doc["episodes"][0]["goal_image_id"] = 1
    bad = write(tmp_path / "bad.json.gz", doc)
    res = CliRunner().invoke(app, ["eval", "run", "--policy", "oracle", "--episodes", "1", "--out",
                                   str(tmp_path / "b"), "--no-progress", *sets[:-2], "--set", f"episodes_file={bad}"])
    assert res.exit_code != 0 and "Traceback" not in res.output
    assert "bad.json.gz" in res.output and "index 0" in res.output and "goal_image_id 1 is out of range" in res.output


def test_data_generate_on_the_glb_scene_with_the_iin_file(glb_episode, tmp_path) -> None:
    """``data generate`` reads the file through the same loader: its samples are IIN ones."""
    scene_dir, path, _ = glb_episode
    res = CliRunner().invoke(app, ["data", "generate", "--episodes", "1", "--out", str(tmp_path / "g"), "--quiet",
                                   "--set", "sim.backend=glb", "--set", f"sim.scene_dir={scene_dir}",
                                   "--set", "sim.camera.res_factor=8", "--set", f"episodes_file={path}"])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "g" / "manifest.json").read_text())["counts"]["samples"] > 0
    rows = pq.read_table(tmp_path / "g" / "rft-00000-of-00001.parquet",
                         columns=["episode_id", "scene_id", "task", "goal", "goal_image"]).to_pylist()
    assert {(r["episode_id"], r["scene_id"], r["task"], r["goal"]) for r in rows} == {
        ("7", "glb/val/00000-procedural-val-00000", "iin", "potted_plant")}
    assert all(r["goal_image"]["bytes"] for r in rows)  # rendered from the file's image_goals[goal_image_id]


def test_decide_runs_the_iin_files_episode(glb_episode, tmp_path) -> None:
    """``decide --episodes-file F --episode 0`` runs the file's first episode on the glb scene
    (digits are an index in the file, as ``eval run`` numbers them: habitat's ids are digits
    too); each JSON line names the file's episode; an index past the file is one line."""
    scene_dir, path, _ = glb_episode
    sets = ["--set", "sim.backend=glb", "--set", f"sim.scene_dir={scene_dir}", "--set", "camera.res_factor=8"]
    res = CliRunner().invoke(app, ["decide", "--episodes-file", str(path), "--episode", "0", "--json",
                                   "--out", str(tmp_path / "d"), *sets])
    assert res.exit_code == 0, res.output
    steps = [json.loads(line) for line in res.output.splitlines() if line.startswith("{")]
    assert steps and {s["episode_id"] for s in steps} == {"7"}
    assert list((tmp_path / "d").glob("*.png"))  # the overlays were written
    res = CliRunner().invoke(app, ["decide", "--episodes-file", str(path), "--episode", "3", "--out",
                                   str(tmp_path / "x"), *sets])
    assert res.exit_code != 0 and "Traceback" not in res.output
    assert "iin.json.gz" in res.output and "holds 1 episodes; index 3" in res.output
