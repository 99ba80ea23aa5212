"""The catalog map's checks and the library, on a synthetic catalog."""

from __future__ import annotations

import pytest
from tests.sh3f_fixtures import Piece, make_install

from compassnav.sim.assets import (
    AssetConfig,
    AssetError,
    AssetLibrary,
    parse_catalog_map,
    read_catalogs,
)
from compassnav.sim.assets.library import map_digest

HEAD = """schema: 1
room_types: [bathroom, kitchen]
distractor_categories: [sink]
"""
GOOD = HEAD + """goals:
  toilet:
    - {id: "Alpha#box1", rooms: [bathroom]}
distractors:
  sink:
    - {id: "Beta#other1", rooms: [bathroom, kitchen]}
excluded:
  - {id: "Alpha#box9", reason: "not a toilet"}
"""


def test_parse_and_query():
    cmap = parse_catalog_map(GOOD, "map.yaml")
    assert [e.id for e in cmap.goals("toilet")] == ["Alpha#box1"]
    assert [e.id for e in cmap.distractors("sink", "kitchen")] == ["Beta#other1"]
    assert cmap.distractors("sink", "bedroom") == ()
    assert [e.id for e in cmap.for_room("bathroom")] == ["Alpha#box1", "Beta#other1"]
    assert cmap.excluded == {"Alpha#box9": "not a toilet"}


@pytest.mark.parametrize("text, message", [
    (HEAD + "goals:\n  throne:\n    - {id: a, rooms: [bathroom]}\n", "unknown category 'throne'"),
    (HEAD + "goals:\n  toilet:\n    - {id: a, rooms: [garage]}\n", "rooms"),
    (HEAD + "goals:\n  toilet:\n    - {id: a}\n", "rooms"),
    (HEAD + "goals:\n  chair:\n    - {id: a, rooms: [kitchen]}\n", "use"),
    (HEAD + "goals:\n  chair:\n    - {id: a, use: throne, rooms: [kitchen]}\n", "use"),
    (HEAD + "goals:\n  toilet:\n    - {id: a, rooms: [bathroom]}\n    - {id: a, rooms: [bathroom]}\n", "mapped twice"),
    (HEAD + "goals:\n  toilet:\n    - {id: a, rooms: [bathroom]}\nexcluded:\n  - {id: a, reason: r}\n", "both mapped and excluded"),
    ("schema: 2\n", "schema"),
    ("goals: [unclosed\n", "not valid YAML"),
])  # fmt: skip
def test_bad_maps_are_refused_naming_the_file(text, message):
    with pytest.raises(AssetError, match=message) as e:
        parse_catalog_map(text, "map.yaml")
    assert e.value.path == "map.yaml"


def test_library_loads_once_and_names_its_source(tmp_path):
    folder, cr = make_install(tmp_path)
    catalog = read_catalogs(AssetConfig(catalog_dir=folder, copyright_file=cr))
    library = AssetLibrary(catalog, parse_catalog_map(GOOD, "map.yaml"), map_digest(GOOD))
    mesh = library.mesh("Alpha#box1")
    assert library.mesh("Alpha#box1") is mesh and mesh.num_triangles == 12
    assert [e.id for e in library.goals("toilet", "bathroom")] == ["Alpha#box1"]
    assert library.goals("toilet", "kitchen") == ()
    source = library.source().as_dict()
    assert source["kind"] == "sweethome3d" and source["digest"] == catalog.digest
    assert source["map_digest"] == map_digest(GOOD) != map_digest(GOOD + "\n")
    assert source["catalogs"]["Alpha"] == {"version": "1.0", "sha256": catalog.infos["Alpha"].digest}
    (line,) = library.attribution_lines(["Alpha#box1"])
    assert "Jane Doe" in line and "CC BY 3.0" in line
    with pytest.raises(AssetError, match="not in the installed catalogs"):
        AssetLibrary(catalog, parse_catalog_map(GOOD.replace("Alpha#box1", "Alpha#gone"), "m"), "x")


def test_openings_are_kept_apart_and_must_be_doors_or_windows(tmp_path):
    text = GOOD.replace("excluded:", "openings:\n  window:\n    - {id: \"Alpha#box2\", rooms: [kitchen]}\nexcluded:")
    cmap = parse_catalog_map(text, "map.yaml")
    assert [e.id for e in cmap.openings_of("window", "kitchen")] == ["Alpha#box2"]
    assert cmap.openings_of("window", "bathroom") == () and cmap.openings_of("door") == ()
    assert "Alpha#box2" not in [e.id for e in cmap.for_room("kitchen")], "an opening is never placed as furniture"
    with pytest.raises(AssetError, match="unknown category 'skylight'"):
        parse_catalog_map(text.replace("  window:", "  skylight:"), "map.yaml")
    with pytest.raises(AssetError, match="mapped twice"):
        parse_catalog_map(text.replace("Alpha#box2", "Alpha#box1"), "map.yaml")
    folder, cr = make_install(tmp_path, alpha=[Piece(), Piece(), Piece(fields={"doorOrWindow": "true"})])
    catalog = read_catalogs(AssetConfig(catalog_dir=folder, copyright_file=cr))
    assert not catalog.by_id()["Alpha#box2"].door_or_window
    with pytest.raises(AssetError, match="doorOrWindow"):
        AssetLibrary(catalog, cmap, map_digest(text))
    window = parse_catalog_map(text.replace("Alpha#box2", "Alpha#box3"), "map.yaml")
    library = AssetLibrary(catalog, window, map_digest(text))
    assert [e.id for e in library.openings("window", "kitchen")] == ["Alpha#box3"]
    assert library.mesh("Alpha#box3").num_triangles == 12 and library.attribution_lines(["Alpha#box3"])
