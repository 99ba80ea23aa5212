"""Houses furnished from the installed Sweet Home 3D catalogs (issue 19, item 2).

The catalog house must keep every promise a primitive house keeps (determinism, pieces in
their rooms, door clearances, view points for every goal instance) with each piece's
footprint the model's own; the manifest and an evaluation's config record the asset
source, and resuming with another source is refused naming both. Tests that need the
catalogs skip, saying so, where they are not installed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import test_house as house_checks  # the primitive houses' checks, run on catalog houses
from compassnav.data.provenance import asset_source, environment, house_digest
from compassnav.data.writer import DatasetWriter, OutputDirError
from compassnav.eval.store import ASSET_SOURCE_KEY, EpisodeStore, RunDirError
from compassnav.sim.assets import AssetConfig, AssetError, catalogs_installed
from compassnav.sim.assets.source import (
    PRIMITIVES_RECORD,
    asset_source_record,
    furniture_library,
    uses_catalog,
)
from compassnav.sim.config import HouseConfig, SimConfig
from compassnav.sim.procedural.catalog_furniture import MAX_SCALE, MIN_SCALE, fit_scale
from compassnav.sim.procedural.furniture import SPECS
from compassnav.sim.procedural.house import House, generate_house
from compassnav.sim.procedural.render_gl import GLRenderer, GLUnavailableError
from compassnav.sim.types import GOAL_CATEGORIES, Camera, CameraIntrinsics, Pose
from test_data_fixtures import make_unit

needs_catalog = pytest.mark.skipif(not catalogs_installed(), reason="no Sweet Home 3D catalogs installed "
                                   "(Debian: apt install sweethome3d-furniture)")  # fmt: skip
CATALOG = HouseConfig(furniture="catalog")
SEEDS = (0, 1, 2, 3, 4, 5)  # together they hold every goal category
FOOTPRINT_TOL_M = 0.002  # a model's mesh bounds vs its piece's box (sizes are rounded to the mm)
FRAME_PX = 96


@pytest.fixture(scope="module")
def houses() -> list[House]:
    if not catalogs_installed():
        pytest.skip("no Sweet Home 3D catalogs installed (Debian: apt install sweethome3d-furniture)")
    return [generate_house(s, CATALOG) for s in SEEDS]


# ---------------------------------------------------------------- sizing (no catalog needed)
def test_fit_scale_keeps_the_largest_size_and_the_scale_window() -> None:
    bed = SPECS["bed"]
    assert fit_scale((2.05, 1.2, 1.0), bed) == (1.0, True)  # inside the range: as the catalog says
    scale, reaches = fit_scale((2.5, 1.5, 1.2), bed)  # too long: shrunk just inside the largest size
    assert reaches and math.isclose(scale, bed.size_max[0] / 2.5)
    assert fit_scale((4.0, 3.0, 2.0), bed) is None  # would need shrinking below MIN_SCALE
    scale, reaches = fit_scale((0.14, 0.78, 0.5), SPECS["tv_monitor"])  # a flat screen, spec on a stand
    assert not reaches and scale == MAX_SCALE
    assert MIN_SCALE < 1.0 < MAX_SCALE


def test_primitives_stay_the_default_and_record_so() -> None:
    assert HouseConfig().furniture == "primitives"
    assert asset_source_record("primitives", None) == PRIMITIVES_RECORD == {"kind": "primitives"}
    assert furniture_library("primitives", None) is None
    assert generate_house(0, build_mesh=False).models == ()


def test_catalog_without_the_catalogs_is_an_error_naming_the_folder(tmp_path: Path) -> None:
    empty = AssetConfig(catalog_dir=tmp_path / "furniture")
    with pytest.raises(AssetError, match=str(tmp_path / "furniture")):
        uses_catalog("catalog", empty)
    assert uses_catalog("auto", empty) is False  # auto falls back to the primitives


# ---------------------------------------------------------------- the catalog house
@needs_catalog
def test_catalog_house_is_deterministic_and_lists_its_models(houses: list[House]) -> None:
    h = houses[0]
    again = generate_house(h.seed, CATALOG)
    assert house_digest(again.navgrid, again.mesh) == house_digest(h.navgrid, h.mesh)
    assert again.models == h.models and len(h.models) > 0
    assert all(p.model is None or p.model in h.models for p in h.placed)
    assert house_digest(h.navgrid, h.mesh) != house_digest(*_plain(h.seed))  # the catalog changed it
    assert uses_catalog("auto") and asset_source_record("auto", 1500) == asset_source_record("catalog", 1500)
    lines = furniture_library("catalog", None).attribution_lines(list(h.models))
    assert len(lines) == len(h.models)


def _plain(seed: int):
    h = generate_house(seed)
    return h.navgrid, h.mesh


@needs_catalog
def test_catalog_houses_keep_the_house_checks(houses: list[House]) -> None:
    house_checks.test_doors_are_passable_and_clear(houses)
    house_checks.test_furniture_never_intersects_walls_or_furniture(houses)
    house_checks.test_objects_have_contiguous_ids_known_categories_and_rooms(houses)
    house_checks.test_every_goal_object_has_view_points_near_and_visible(houses)
    shown = {o.category for h in houses for o in h.objects}
    assert set(GOAL_CATEGORIES) <= shown, f"goal categories never placed: {set(GOAL_CATEGORIES) - shown}"
    modelled = {p.category for h in houses for p in h.placed if p.model is not None}
    assert set(GOAL_CATEGORIES) <= modelled  # every goal category is shown by catalog models


@needs_catalog
def test_each_model_fills_its_pieces_footprint(houses: list[House]) -> None:
    h = houses[0]
    for obj, p in zip(h.objects, h.placed, strict=True):
        if p.model is None:
            continue
        pts = h.mesh.positions[h.mesh.instance == obj.id]
        x0, y0, x1, y1 = p.box
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        assert np.allclose([lo[0], lo[1], hi[0], hi[1]], [x0, y0, x1, y1], atol=FOOTPRINT_TOL_M), p
        assert math.isclose(hi[2], p.top, abs_tol=FOOTPRINT_TOL_M) and math.isclose(lo[2], p.elevation, abs_tol=FOOTPRINT_TOL_M)


@needs_catalog
def test_gl_draws_the_goal_models(houses: list[House]) -> None:
    h = next(h for h in houses if any(p.model and p.category in GOAL_CATEGORIES for p in h.placed))
    goal = next(o for o, p in zip(h.objects, h.placed, strict=True) if p.model and o.category in GOAL_CATEGORIES)
    vx, vy = goal.view_points[0]
    cam = Camera(CameraIntrinsics(FRAME_PX, FRAME_PX, math.radians(90.0)), 1.2, -0.4)
    try:
        gl = GLRenderer(h.mesh, cam)
    except GLUnavailableError as e:  # pragma: no cover - CI installs Mesa EGL
        pytest.skip(f"no EGL context: {e}")
    with gl:
        ids = gl.render_instance(Pose(float(vx), float(vy), math.atan2(goal.center[1] - vy, goal.center[0] - vx)))
    assert (ids == goal.id).any(), f"{goal.category} {goal.id} not in the frame from its view point"


# ---------------------------------------------------------------- records and mixes
@needs_catalog
def test_the_manifest_records_the_asset_source_and_resume_refuses_a_mix(tmp_path: Path) -> None:
    catalog = asset_source(SimConfig(house=CATALOG))
    assert catalog["kind"] == "sweethome3d" and len(catalog["digest"]) == 64 and catalog["catalogs"]
    assert asset_source(SimConfig()) == PRIMITIVES_RECORD
    render = {"name": "ray", "driver": "embree"}
    w = DatasetWriter(tmp_path, num_units=4, seed=0, config={"a": 1}, units_per_shard=2,
                      environment=environment(render, catalog))
    w.add(make_unit(0))
    w.add(make_unit(1))
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["environment"]["asset_source"] == catalog
    with pytest.raises(OutputDirError, match=r"furnished from the sweethome3d catalogs .*from the procedural primitives"):
        DatasetWriter(tmp_path, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, resume=True,
                      environment=environment(render, PRIMITIVES_RECORD))
    full = asset_source(SimConfig(house=HouseConfig(furniture="catalog", model_triangles=None)))
    assert "lod" in catalog and "lod" not in full  # the same catalogs at another level of detail: other houses
    with pytest.raises(OutputDirError, match=r"\(digest \w+, models simplified by meshlab[^)]*:1500:[^)]*\), this run's "
                       r"from the sweethome3d catalogs \(digest \w+\)"):
        DatasetWriter(tmp_path, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, resume=True,
                      environment=environment(render, full))
    resumed = DatasetWriter(tmp_path, num_units=4, seed=0, config={"a": 1}, units_per_shard=2, resume=True,
                            environment=environment(render, catalog))
    assert resumed.pending_units() == [2, 3]


@needs_catalog
def test_an_evaluation_resumed_with_another_asset_source_is_refused(tmp_path: Path) -> None:
    catalog = asset_source(SimConfig(house=CATALOG))
    EpisodeStore(tmp_path, {"a": 1, ASSET_SOURCE_KEY: dict(PRIMITIVES_RECORD)}, resume=False)
    with pytest.raises(RunDirError, match=r"procedural primitives.*sweethome3d catalogs"):
        EpisodeStore(tmp_path, {"a": 1, ASSET_SOURCE_KEY: catalog}, resume=True)
    EpisodeStore(tmp_path, {"a": 1, ASSET_SOURCE_KEY: dict(PRIMITIVES_RECORD)}, resume=True)


@needs_catalog
def test_export_refuses_a_catalog_dataset_the_installed_catalogs_did_not_make(tmp_path: Path) -> None:
    from compassnav.data.exports import ExportError, export

    catalog = asset_source(SimConfig(house=CATALOG))
    other = {**catalog, "digest": "0" * 64}
    for name, source in (("same", catalog), ("other", other), ("plain", PRIMITIVES_RECORD)):
        w = DatasetWriter(tmp_path / name, num_units=1, seed=0, config={}, units_per_shard=1,
                          environment=environment({"name": "ray", "driver": "embree"}, source))
        w.add(make_unit(0))
        w.close()
    export(tmp_path / "same", "easyr1", tmp_path / "same-out")
    export(tmp_path / "plain", "easyr1", tmp_path / "plain-out")
    with pytest.raises(ExportError, match=r"digest 000000000000\).*installed ones are from the sweethome3d"):
        export(tmp_path / "other", "easyr1", tmp_path / "other-out")


def test_a_record_without_an_asset_source_counts_as_the_primitives() -> None:
    from compassnav.sim.assets.source import PRIMITIVES_RECORD, mixed_sources

    assert mixed_sources(None, dict(PRIMITIVES_RECORD)) is None  # written before sources were recorded
    catalog = {"kind": "sweethome3d", "digest": "ab" * 32}
    assert "procedural primitives" in mixed_sources(None, catalog)
