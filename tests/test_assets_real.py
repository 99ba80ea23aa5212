"""The installed Debian catalogs (sweethome3d-furniture 1.8) and the reviewed map.

Skipped only where the package is absent (``make test`` installs it as root)."""

from __future__ import annotations

import numpy as np
import pytest

from compassnav.sim.assets import (
    AssetError,
    AssetLibrary,
    attribution_lines,
    catalogs_installed,
    load_catalog_map,
    load_model,
    read_catalogs,
)
from compassnav.sim.procedural.furniture import DISTRACTOR_CATEGORIES, ROOM_PRIORS
from compassnav.sim.types import GOAL_CATEGORIES

pytestmark = pytest.mark.skipif(
    not catalogs_installed(), reason="Debian package sweethome3d-furniture is not installed "
    "(apt-get install sweethome3d-furniture; make system-deps does it as root)")  # fmt: skip

# models per goal category after the review (catalog_map.yaml's comments say why)
REVIEWED_GOALS = {"chair": 45, "sofa": 21, "bed": 13, "toilet": 3, "tv_monitor": 5, "potted_plant": 14}


@pytest.fixture(scope="module")
def catalog():
    return read_catalogs()


@pytest.fixture(scope="module")
def cmap():
    return load_catalog_map()


def test_the_five_catalogs_and_their_licences(catalog):
    per = {stem: sum(m.catalog == stem for m in catalog.models) for stem in catalog.infos}
    assert per == {"BlendSwap-CC-0": 175, "BlendSwap-CC-BY": 135, "KatorLegaz": 90, "Reallusion": 25, "Scopia": 395}
    assert catalog.skipped == ()
    spdx = {stem: info.licence.licence.spdx for stem, info in catalog.infos.items()}
    assert spdx == {"BlendSwap-CC-0": "CC0-1.0", "BlendSwap-CC-BY": "CC-BY-3.0", "KatorLegaz": "CC-BY-3.0-US",
                    "Reallusion": "CC-BY-3.0-US", "Scopia": "CC-BY-3.0"}  # fmt: skip
    assert len({m.id for m in catalog.models}) == len(catalog.models)
    assert all(m.width > 0 and m.depth > 0 and m.height > 0 for m in catalog.models)
    euro = next(m for m in catalog.models if m.id == "Scopia#billet-10-euros")
    assert euro.name == "Bill 10\u20ac"  # a \u20ac escape in the catalog
    assert len(catalog.digest) == 64


def test_map_ids_exist_and_counts_after_review(catalog, cmap):
    models = cmap.models(catalog)  # raises if an id is not installed
    assert {c: len(cmap.goals(c)) for c in GOAL_CATEGORIES} == REVIEWED_GOALS
    assert set(cmap.room_types) == set(ROOM_PRIORS)
    assert cmap.distractor_categories == DISTRACTOR_CATEGORIES
    assert all(cmap.distractors(c) for c in DISTRACTOR_CATEGORIES)
    by_id = catalog.by_id()
    assert set(cmap.excluded) <= set(by_id) and not set(cmap.excluded) & set(models)
    # nothing outdoors or human is mapped
    assert not {m.category for m in models.values()} & {"Exterior", "Vehicles", "Characters"}
    assert not any(by_id[i].catalog == "Reallusion" for i in models)
    # the example: a toilet paper dispenser is not a toilet
    assert all("paper" not in by_id[e.id].name.lower() for e in cmap.goals("toilet"))
    for room in ROOM_PRIORS:
        assert cmap.for_room(room), room


def test_a_toilet_faces_plus_x_with_its_cistern_at_the_back(catalog, cmap):
    by_id = catalog.by_id()
    for entry in cmap.goals("toilet"):
        model = by_id[entry.id]
        asset = load_model(catalog.info(model).path, model, missing_textures="diffuse")
        lo, hi = asset.bounds
        np.testing.assert_allclose(hi - lo, model.size_m, rtol=1e-4, atol=1e-4)
        assert lo[2] == pytest.approx(0.0, abs=1e-6)
        pos = np.concatenate([p.positions for p in asset.parts])
        top = pos[pos[:, 2] > 0.85 * model.height]  # the cistern's top
        assert top[:, 0].mean() < 0.0, entry.id  # behind the centre: the bowl faces +x


def test_a_catalog_model_without_its_mtl_is_an_error_naming_it(catalog):
    model = catalog.by_id()["Scopia#kids_shelves"]
    with pytest.raises(AssetError) as e:
        load_model(catalog.info(model).path, model, missing_textures="diffuse")
    assert e.value.path.endswith("Scopia.sh3f!/scopia/kids_shelves/kids_shelves_sh3d.mtl")


def test_attribution_for_every_mapped_model(catalog, cmap):
    models = list(cmap.models(catalog).values())
    lines = attribution_lines(catalog, models)
    assert len(lines) == len(models)
    cc_by = [m for m in models if catalog.info(m).licence.licence.attribution]
    assert len(cc_by) == sum("no attribution required" not in line for line in lines)
    for m in cc_by:
        line = next(line for line in lines if f"({m.id})" in line)
        assert m.creator in line and "CC BY 3.0" in line and "creativecommons.org/licenses/by/3.0" in line


@pytest.mark.slow
def test_every_mapped_model_loads_at_its_catalog_size(catalog, cmap):
    missing_texture = []
    for model in cmap.models(catalog).values():
        asset = load_model(catalog.info(model).path, model, missing_textures="diffuse")
        lo, hi = asset.bounds
        np.testing.assert_allclose(hi - lo, model.size_m, rtol=1e-3, atol=1e-3, err_msg=model.id)
        assert abs(lo[0] + hi[0]) < 1e-3 and abs(lo[1] + hi[1]) < 1e-3 and abs(lo[2]) < 1e-6
        assert all(np.isfinite(p.normals).all() for p in asset.parts)
        if asset.missing_textures:
            missing_texture.append(model.id)
    # the upstream archives lack some textures (absolute Windows paths, normal maps);
    # these models are drawn in their diffuse colour, as Sweet Home 3D draws them
    assert set(missing_texture) == MISSING_TEXTURE


MISSING_TEXTURE = {
    # mapped models whose MTL names a texture the Debian archive does not ship
    "Scopia#bar_chair", "Scopia#tubular_chair", "Scopia#beige_sofa", "Scopia#beige_sofa_2seats",
    "Blend Swap CC-0#bed1", "Blend Swap CC-0#bed2", "Scopia#iron_bed", "Blend Swap CC-BY#luckyBamboo",
}


def test_installed_library_source_and_cache():
    library = AssetLibrary.installed()
    source = library.source().as_dict()
    assert sorted(source["catalogs"]) == ["BlendSwap-CC-0", "BlendSwap-CC-BY", "KatorLegaz", "Reallusion", "Scopia"]
    assert all(c["version"] == "1.8" for c in source["catalogs"].values())
    assert [e.id for e in library.goals("toilet", "kitchen")] == []
    toilet = library.goals("toilet", "bathroom")[0].id
    assert library.mesh(toilet) is library.mesh(toilet)
