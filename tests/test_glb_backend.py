"""The glb scene backend (issue 20, items 1, 2, 5): an exported procedural house read back.

Round trip: ``export_scenes`` writes a primitives val house in HM3D v0.2's layout; the glb
backend loads it. At the same poses the instance masks and depth must agree with the
procedural render, the navigable grids (rebuilt from the mesh by downward rays) overlap,
the geodesics to the same goal sets agree within one grid cell, and bad input is named by file and line.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from compassnav.cli.main import app
from compassnav.sim.assets import catalogs_installed
from compassnav.sim.config import SimConfig
from compassnav.sim.factory import make_simulator
from compassnav.sim.glb.scene import GlbSceneError, read_semantic_txt
from compassnav.sim.glb.simulator import GlbSimulator, load_glb_house
from compassnav.sim.habitat_export import export_scenes
from compassnav.sim.types import GOAL_CATEGORIES, Pose

CFG = {"camera": {"res_factor": 8}, "renderer": "ray"}


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("glb") / "ds"
    export_scenes(out, "val", 1, SimConfig(**CFG), episodes_per_scene=0)
    return out


@pytest.fixture(scope="module")
def sims(exported):
    proc = make_simulator(SimConfig(**CFG))
    glb = make_simulator(SimConfig(**CFG, backend="glb", scene_dir=str(exported)))
    assert isinstance(glb, GlbSimulator)
    proc.load_scene("procedural/val/00000")
    glb.load_scene(glb.scenes("val")[0])
    yield proc, glb
    proc.close()
    glb.close()


def test_scenes_lists_the_split_folders(sims) -> None:
    _, glb = sims
    assert list(glb.scenes("val")) == ["glb/val/00000-procedural-val-00000"]
    with pytest.raises(ValueError, match="no split 'train'"):
        glb.scenes("train")


def test_objects_are_the_houses(sims) -> None:
    proc, glb = sims
    assert sorted((o.id, o.category) for o in glb.objects) == sorted((o.id, o.category) for o in proc.objects)
    for o in glb.objects:
        p = next(q for q in proc.objects if q.id == o.id)
        assert np.allclose(o.center[:2], p.center[:2], atol=0.05)  # z: the mesh box, not the nominal one


def test_masks_and_depth_agree_with_the_procedural_render(sims) -> None:
    proc, glb = sims
    rng = np.random.default_rng(0)
    free = proc.navgrid.free_points()
    free = free[glb.navgrid.is_navigable(free)]
    for p in free[rng.choice(len(free), 5, replace=False)]:
        pose = Pose(float(p[0]), float(p[1]), float(rng.uniform(-np.pi, np.pi)))
        a, b = proc.render_at(pose), glb.render_at(pose)
        assert np.mean(a.instance == b.instance) >= 0.99
        both = (a.depth > 0) & (b.depth > 0)
        assert np.mean(both) > 0.95
        assert np.median(np.abs(a.depth - b.depth)[both]) <= 0.01


STARTS = 40  # random starts per house, on cells free in both grids
LABEL_TOLERANCE_CELLS = 1  # the issue: geodesic labels within one grid cell


def _grids_and_geodesics_agree(proc, glb, seed: int = 1) -> float:
    """Grid IoU >= 0.99, and every goal category's geodesic from the same starts within one
    cell (measured: 0.02 m at most on val houses 0-3, primitives and catalog); returns the
    largest difference in metres."""
    pts = proc.navgrid.cell_to_world(np.argwhere(np.ones(proc.navgrid.shape, bool)))
    a, b = proc.navgrid.is_navigable(pts), glb.navgrid.is_navigable(pts)
    iou = (a & b).sum() / (a | b).sum()
    assert iou >= 0.99, iou
    rng = np.random.default_rng(seed)
    both = pts[a & b]
    starts = both[rng.choice(len(both), min(STARTS, len(both)), replace=False)]
    checked, worst = 0, 0.0
    for cat in GOAL_CATEGORIES:
        gp = [o.view_points for o in proc.objects if o.category == cat and len(o.view_points)]
        gg = [o.view_points for o in glb.objects if o.category == cat and len(o.view_points)]
        assert bool(gp) == bool(gg), cat
        if gp:
            d1 = proc.geodesic_distance(starts, np.concatenate(gp))
            d2 = glb.geodesic_distance(starts, np.concatenate(gg))
            gap = float(np.abs(d1 - d2).max())
            assert gap <= LABEL_TOLERANCE_CELLS * glb.navgrid.cell_size, (cat, gap)
            worst, checked = max(worst, gap), checked + 1
    assert checked >= 2
    return worst


def test_navigable_grid_and_geodesics_agree(sims) -> None:
    _grids_and_geodesics_agree(*sims)


@pytest.mark.slow
@pytest.mark.parametrize("furniture", ["primitives", "catalog"])
def test_geodesics_agree_on_more_houses(furniture, tmp_path) -> None:
    """Val houses 1-3 (primitives) and 0-1 (catalog models, where installed) round-trip too."""
    if furniture == "catalog" and not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed (Debian: apt install sweethome3d-furniture)")
    houses = range(1, 4) if furniture == "primitives" else range(2)
    cfg = {**CFG, "house": {"furniture": furniture}}
    export_scenes(tmp_path / "ds", "val", len(houses), SimConfig(**cfg), episodes_per_scene=0,
                  scene_offset=houses[0])
    proc = make_simulator(SimConfig(**cfg))
    glb = make_simulator(SimConfig(**cfg, backend="glb", scene_dir=str(tmp_path / "ds")))
    try:
        for index, scene in zip(houses, glb.scenes("val"), strict=True):
            proc.load_scene(f"procedural/val/{index:05d}")
            glb.load_scene(scene)
            _grids_and_geodesics_agree(proc, glb)
    finally:
        proc.close()
        glb.close()


def _copy(exported: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "ds"
    shutil.copytree(exported, dst)
    return next((dst / "val").iterdir())


def test_bad_input_is_named(exported, tmp_path) -> None:
    folder = _copy(exported, tmp_path)
    txt = next(folder.glob("*.semantic.txt"))
    lines = txt.read_text().splitlines()
    txt.write_text("\n".join([lines[0], lines[1], "7,XYZ,chair,0", *lines[2:]]) + "\n")
    with pytest.raises(GlbSceneError, match=r"semantic\.txt:3: expected"):
        read_semantic_txt(txt)
    txt.write_text("\n".join([lines[0], *lines[2:]]) + "\n")  # instance 1's colour no longer listed
    with pytest.raises(GlbSceneError, match=r"semantic\.glb: 1 vertex colour"):
        load_glb_house(folder, SimConfig(**CFG))
    txt.unlink()
    with pytest.raises(GlbSceneError, match=r"semantic\.txt: missing"):
        load_glb_house(folder, SimConfig(**CFG))


def test_sim_scenes_cli_lists_good_and_bad(exported, tmp_path) -> None:
    folder = _copy(exported, tmp_path)
    shutil.copytree(folder, folder.parent / "broken")
    next((folder.parent / "broken").glob("*.semantic.txt")).write_text("not a header\n")
    result = CliRunner().invoke(app, ["sim", "scenes", "--scene-dir", str(tmp_path / "ds"), "--set",
                                      "camera.res_factor=8"])
    assert result.exit_code == 0, result.output
    assert "ok   glb/val/00000-procedural-val-00000" in result.output
    assert "FAIL glb/val/broken" in result.output and "semantic.txt:1" in result.output
    assert "2 scene(s) found, 1 readable, 1 not" in result.output


def test_one_spelling_of_the_backend_works_for_preview_decide_generate_and_eval(exported, tmp_path) -> None:
    """`--set sim.backend=glb --set sim.scene_dir=DIR` (the issue's spelling) for every command
    that loads scenes; the sim-rooted commands also take it without the prefix."""
    from typer.testing import CliRunner

    from compassnav.cli.main import app

    glb = ["--set", "sim.backend=glb", "--set", f"sim.scene_dir={exported}"]
    low = ["--set", "sim.camera.res_factor=8"]
    runner = CliRunner()
    res = runner.invoke(app, ["sim", "preview", "--split", "val", "--seed", "0", "--out", str(tmp_path / "p.png"), *glb])
    assert res.exit_code == 0 and (tmp_path / "p.png").is_file(), res.output
    res = runner.invoke(app, ["decide", "--split", "val", "--episode", "0", "--steps", "1", "--out", str(tmp_path / "d"),
                              *glb, *low])
    assert res.exit_code == 0 and "glb/val/" in res.output, res.output
    res = runner.invoke(app, ["data", "generate", "--split", "val", "--episodes", "2", "--out", str(tmp_path / "g"),
                              "--quiet", *glb, *low])
    assert res.exit_code == 0, res.output
    manifest = json.loads((tmp_path / "g" / "manifest.json").read_text())
    assert manifest["counts"]["samples"] > 0
    res = runner.invoke(app, ["eval", "run", "--policy", "oracle", "--episodes", "2", "--out", str(tmp_path / "e"),
                              "--no-progress", *glb, *low])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "e" / "results.json").read_text())["overall"]["sr"] == 1.0


def test_habitat_episode_files_run_on_the_glb_backend_and_a_start_off_the_floor_is_named(tmp_path) -> None:
    """The export's ObjectNav episode file (habitat's GLB paths as scene ids) drives eval run
    and data generate on the imported scenes; a start moved 2 m off the floor is an error
    naming the episode, and a unit of data generation skips it, counted."""
    import gzip

    from typer.testing import CliRunner

    from compassnav.cli.main import app

    out = tmp_path / "ds"
    export_scenes(out, "val", 1, SimConfig(**CFG), episodes_per_scene=3)
    (content,) = sorted((out / "episodes" / "objectnav" / "val" / "content").glob("*.json.gz"))
    glb = ["--set", "sim.backend=glb", "--set", f"sim.scene_dir={out}", "--set", "sim.camera.res_factor=8",
           "--set", f"episodes_file={content}"]
    runner = CliRunner()
    res = runner.invoke(app, ["eval", "run", "--policy", "oracle", "--episodes", "3", "--out", str(tmp_path / "e"),
                              "--no-progress", *glb])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "e" / "results.json").read_text())["overall"]["sr"] == 1.0
    res = runner.invoke(app, ["data", "generate", "--episodes", "3", "--out", str(tmp_path / "g"), "--quiet", *glb])
    assert res.exit_code == 0, res.output
    doc = json.loads(gzip.decompress(content.read_bytes()))
    doc["episodes"][0]["start_position"][0] -= 50.0  # habitat x: 50 m outside the house
    bad = tmp_path / "bad.json.gz"
    bad.write_bytes(gzip.compress(json.dumps(doc).encode()))
    off = [*glb[:-2], "--set", f"episodes_file={bad}"]
    res = runner.invoke(app, ["eval", "run", "--policy", "oracle", "--episodes", "1", "--out", str(tmp_path / "b"),
                              "--no-progress", *off])
    assert res.exit_code != 0 and "from the navigable floor" in res.output and "Traceback" not in res.output
    res = runner.invoke(app, ["data", "generate", "--episodes", "3", "--out", str(tmp_path / "gb"), "--quiet", *off])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "gb" / "manifest.json").read_text())["counts"]["units_skipped"] == 1


def test_sim_episodes_on_the_glb_backend_writes_what_eval_run_runs(exported, tmp_path) -> None:
    """`sim episodes` with the glb backend samples the scene folders' episodes under the one
    numbering: `eval run` over the file and `eval run` without it run the same episodes."""
    glb = ["--set", "sim.backend=glb", "--set", f"sim.scene_dir={exported}"]
    low = ["--set", "sim.camera.res_factor=8"]
    runner = CliRunner()
    path = tmp_path / "eps.json.gz"
    res = runner.invoke(app, ["sim", "episodes", "--split", "val", "--count", "2", "--out", str(path), *glb, *low])
    assert res.exit_code == 0 and "ids glb/val/00000-procedural-val-00000:objectnav:0:00000" in res.output, res.output
    rows = {}
    for name, extra in (("file", ["--set", f"episodes_file={path}"]), ("sampled", [])):
        res = runner.invoke(app, ["eval", "run", "--policy", "oracle", "--episodes", "2", "--out", str(tmp_path / name),
                                  "--no-progress", *glb, *low, *extra])
        assert res.exit_code == 0, res.output
        lines = (tmp_path / name / "episodes.jsonl").read_text().splitlines()
        rows[name] = [(r["scene_id"], r["category"], round(r["geodesic_distance"], 4)) for r in map(json.loads, lines)]
    assert rows["file"] == rows["sampled"] and len(rows["file"]) == 2
    res = runner.invoke(app, ["sim", "episodes", "--split", "val", "--count", "3", "--out", str(path), *glb, *low])
    assert res.exit_code != 0 and "need scene 1 of split 'val', which has 1" in res.output
