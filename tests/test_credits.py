"""Credits (issue 19, item 5): every dataset, export card and evaluation run lists the
catalog models it shows with creator, catalog and licence, and a CC BY model never
appears without its attribution; primitives datasets list nothing and say so.

The catalog tests generate a real, tiny, seeded dataset (2 episodes at res_factor 8) from
the installed Sweet Home 3D catalogs and skip, saying so, where they are not installed.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from compassnav.config import load_config
from compassnav.data.config import GenDataConfig
from compassnav.data.exports import ExportError, export
from compassnav.data.exports.common import ATTRIBUTION_METADATA
from compassnav.data.generate import generate_dataset
from compassnav.data.provenance import environment
from compassnav.data.writer import DatasetWriter
from compassnav.eval.config import EvalConfig
from compassnav.eval.report import write_report
from compassnav.eval.run import run_eval
from compassnav.sim.assets import catalogs_installed
from compassnav.sim.assets.credits import (
    ATTRIBUTION_FILE,
    NO_MODELS,
    attribution_markdown,
    credits_record,
    missing_credits,
)
from compassnav.sim.assets.source import PRIMITIVES_RECORD
from compassnav.sim.procedural.simulator import build_house
from test_data_fixtures import make_unit

NO_CATALOG = "no Sweet Home 3D catalogs installed (Debian: apt install sweethome3d-furniture)"
needs_catalog = pytest.mark.skipif(not catalogs_installed(), reason=NO_CATALOG)
TINY = ["sim.camera.res_factor=8", "split=val", "units_per_shard=1"]
CATALOG = ["sim.house.furniture=catalog"]
EPISODES = 2
EVAL_SMALL = ["sim.camera.width=96", "sim.camera.height=72", "artifacts.frames=false", "artifacts.video=false",
              "artifacts.trajectory_map=false", "split=val", "episodes_per_scene=1"]


def _generate(out: Path, *extra: str, resume: bool = False) -> dict:
    cfg = load_config(GenDataConfig, None, [*TINY, *extra])
    return generate_dataset(cfg, episodes=EPISODES, seed=0, out=out, render={"name": "ray", "driver": "embree"},
                            resume=resume)


def _shown(manifest: dict) -> set[str]:
    """What the dataset's houses show, built again here (the test's independent check)."""
    cfg = load_config(GenDataConfig, None, [*TINY, *CATALOG])
    scenes = {f"procedural/val/{cfg.scene_offset + s['unit'] // cfg.episodes_per_scene}"
              for sh in manifest["shards"] for s in sh["unit_stats"] if s["samples"]}
    return {m for sid in scenes for m in build_house(sid, cfg.sim, build_mesh=False).models}


@pytest.fixture(scope="module")
def catalog_dataset(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    if not catalogs_installed():
        pytest.skip(NO_CATALOG)
    out = tmp_path_factory.mktemp("credits") / "rft"
    return out, _generate(out, *CATALOG)


def _check_credits(record: dict, shown: set[str]) -> None:
    ids = [m["id"] for m in record["models"]]
    assert ids == sorted(shown) and ids, "every model the houses show, once each, sorted"
    for m in record["models"]:
        assert m["creator"] and m["catalog"] and m["licence"] in ("CC0-1.0", "CC-BY-3.0", "CC-BY-3.0-US")
        assert m["attribution_required"] == m["licence"].startswith("CC-BY")
        assert m["name"] in m["credit"] and m["creator"] in m["credit"] and m["licence_url"] in m["credit"]
    assert any(m["attribution_required"] for m in record["models"]), "the seeded houses show CC BY models"


# ---------------------------------------------------------------- datasets
@needs_catalog
def test_a_catalog_dataset_lists_every_model_its_houses_show(catalog_dataset: tuple[Path, dict]) -> None:
    out, manifest = catalog_dataset
    assert manifest["status"] == "complete" and manifest["counts"]["samples"] > 0
    shown = _shown(manifest)
    assert set().union(*(sh["models"] for sh in manifest["shards"])) == shown
    _check_credits(manifest["attribution"], shown)
    text = (out / ATTRIBUTION_FILE).read_text(encoding="utf-8")
    assert text == attribution_markdown(manifest["attribution"])
    for m in manifest["attribution"]["models"]:  # a CC BY model never without its credit line
        assert f"- {m['credit']}" in text and m["id"] in text
    assert missing_credits(manifest, out) is None


@needs_catalog
def test_resume_keeps_the_credits_of_the_shards_it_keeps(catalog_dataset: tuple[Path, dict], tmp_path: Path) -> None:
    out, manifest = catalog_dataset
    copy = tmp_path / "rft"
    shutil.copytree(out, copy)
    (copy / manifest["shards"][1]["file"]).unlink()  # a damaged group: regenerated on resume
    damaged = json.loads((copy / "manifest.json").read_text())
    del damaged["shards"][0]["models"]  # a shard from before shards recorded their models
    (copy / "manifest.json").write_text(json.dumps(damaged))
    assert missing_credits(damaged, copy) is not None  # export would refuse it as it is
    resumed = _generate(copy, *CATALOG, resume=True)
    assert resumed["attribution"] == manifest["attribution"] and resumed["shards"] == manifest["shards"]
    assert (copy / ATTRIBUTION_FILE).read_text() == (out / ATTRIBUTION_FILE).read_text()


def test_a_primitives_dataset_lists_no_models_and_says_so(tmp_path: Path) -> None:
    manifest = _generate(tmp_path / "rft")
    assert manifest["attribution"] == {"kind": "primitives", "note": NO_MODELS, "models": []}
    assert all(sh["models"] == [] for sh in manifest["shards"])
    assert NO_MODELS in (tmp_path / "rft" / ATTRIBUTION_FILE).read_text()
    export(tmp_path / "rft", "llamafactory", tmp_path / "lf")
    assert NO_MODELS in (tmp_path / "lf" / "README.md").read_text()
    with pytest.raises(ValueError, match="procedural primitives"):
        credits_record(PRIMITIVES_RECORD, ["Scopia#tv"])


def test_the_writer_credits_only_units_that_wrote_samples(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path, num_units=2, seed=0, config={}, units_per_shard=2,
                      environment=environment({"name": "ray", "driver": "embree"}, {"kind": "sweethome3d", "digest": "0" * 64}))
    empty = make_unit(1)
    empty.samples, empty.models = [], ("Scopia#tv",)
    w.add(make_unit(0))
    w.add(empty)
    assert w.manifest()["shards"][0]["models"] == [] and w.manifest()["attribution"]["models"] == []


# ---------------------------------------------------------------- exports
@needs_catalog
@pytest.mark.parametrize("fmt", ["llamafactory", "hf", "verl"])
def test_export_cards_carry_the_datasets_attribution(catalog_dataset: tuple[Path, dict], tmp_path: Path, fmt: str) -> None:
    out, manifest = catalog_dataset
    export(out, fmt, tmp_path / fmt)
    card = (tmp_path / fmt / "README.md").read_text()
    assert attribution_markdown(manifest["attribution"], 2) in card
    assert (tmp_path / fmt / ATTRIBUTION_FILE).read_text() == (out / ATTRIBUTION_FILE).read_text()


@needs_catalog
def test_an_easyr1_export_keeps_its_directory_to_shards_and_credits_beside_and_inside(
        catalog_dataset: tuple[Path, dict], tmp_path: Path) -> None:
    out, _ = catalog_dataset
    export(out, "easyr1", tmp_path / "easyr1")
    shards = sorted((tmp_path / "easyr1").iterdir())
    assert all(p.suffix == ".parquet" for p in shards)  # EasyR1 picks its loader by the first file
    credits = (out / ATTRIBUTION_FILE).read_text()
    assert (tmp_path / f"easyr1.{ATTRIBUTION_FILE}").read_text() == credits
    assert pq.read_schema(shards[0]).metadata[ATTRIBUTION_METADATA].decode() == credits


@needs_catalog
def test_export_refuses_a_catalog_dataset_whose_attribution_was_removed(catalog_dataset: tuple[Path, dict],
                                                                        tmp_path: Path) -> None:
    out, manifest = catalog_dataset
    for name, edit in (("field", lambda d, m: m.pop("attribution")),
                       ("entry", lambda d, m: m["attribution"]["models"].pop()),
                       ("file", lambda d, m: (d / ATTRIBUTION_FILE).unlink()),
                       ("edited", lambda d, m: (d / ATTRIBUTION_FILE).write_text("# Attribution\n"))):
        copy = tmp_path / name
        shutil.copytree(out, copy)
        m = json.loads((copy / "manifest.json").read_text())
        edit(copy, m)
        (copy / "manifest.json").write_text(json.dumps(m))
        with pytest.raises(ExportError, match=r"attribution|ATTRIBUTION\.md"):
            export(copy, "llamafactory", tmp_path / f"{name}-out")
        assert not (tmp_path / f"{name}-out").exists()


# ---------------------------------------------------------------- evaluation runs
@needs_catalog
def test_an_evaluation_run_lists_the_models_of_its_scenes(tmp_path: Path) -> None:
    cfg = load_config(EvalConfig, None, [*EVAL_SMALL, *CATALOG])
    results = run_eval(cfg, 2, tmp_path / "run", progress=False)
    rows = [json.loads(x) for x in (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()]
    shown = {m for r in rows for m in build_house(r["scene_id"], cfg.sim, build_mesh=False).models}
    assert {m for r in rows for m in r["models"]} == shown
    _check_credits(results["attribution"], shown)
    text = attribution_markdown(results["attribution"])
    assert (tmp_path / "run" / ATTRIBUTION_FILE).read_text() == text
    assert attribution_markdown(results["attribution"], 2) in (tmp_path / "run" / "results.md").read_text()
    page = write_report(tmp_path / "run").read_text()
    assert 'id="attribution"' in page
    for m in results["attribution"]["models"]:
        assert m["creator"] in page and m["licence"] in page
    # a run whose lines predate the lists: resumed, it looks the scenes up and credits the same
    lines = [dict(r) for r in rows]
    for r in lines:
        r.pop("models")
    from compassnav.eval.store import seal

    (tmp_path / "run" / "episodes.jsonl").write_bytes(b"".join(seal({k: v for k, v in r.items() if k != "line_sha256"})
                                                              for r in lines))
    again = run_eval(cfg, 2, tmp_path / "run", resume=True, progress=False)
    assert again["attribution"] == results["attribution"]


def test_a_primitives_evaluation_says_no_third_party_models(tmp_path: Path) -> None:
    cfg = load_config(EvalConfig, None, EVAL_SMALL)
    results = run_eval(cfg, 1, tmp_path / "run", progress=False)
    assert results["attribution"]["models"] == [] and NO_MODELS in (tmp_path / "run" / ATTRIBUTION_FILE).read_text()
    assert NO_MODELS in write_report(tmp_path / "run").read_text()
