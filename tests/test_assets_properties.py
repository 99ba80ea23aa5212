"""Java .properties parsing as the Sweet Home 3D catalogs need it."""

from __future__ import annotations

import pytest

from compassnav.sim.assets import AssetError, indexed, parse_properties


def test_escapes_separators_comments_and_continuations():
    text = (
        "# a comment\n"
        "! another comment\n"
        "name#1=Bill 10\\u20ac\n"
        "name#2 = Frame H\xf4i An\n"
        "key\\=with\\:colon : value\\tTab\\\\back\n"
        "spaced value here\n"
        "long=first \\\n"
        "     second\n"
        "dropOnTopElevation#-1\n"
        "   indented=yes\n"
        "empty=\n"
    )
    props = parse_properties(text.encode("latin-1"), "test.properties")
    assert props["name#1"] == "Bill 10\u20ac"
    assert props["name#2"] == "Frame H\u00f4i An"  # ISO-8859-1 bytes, as Properties.load reads them
    assert props["key=with:colon"] == "value\tTab\\back"
    assert props["spaced"] == "value here"
    assert props["long"] == "first second"
    assert props["dropOnTopElevation#-1"] == ""
    assert props["indented"] == "yes"
    assert props["empty"] == ""
    assert not any(k.startswith(("#", "!")) for k in props)


def test_even_backslashes_do_not_continue_and_later_keys_win():
    props = parse_properties(b"a=ends with backslash\\\\\nb=1\nb=2\n", "x")
    assert props == {"a": "ends with backslash\\", "b": "2"}


def test_malformed_unicode_escape_names_file_and_line():
    with pytest.raises(AssetError) as e:
        parse_properties(b"ok=1\nbad=\\u12G4\n", "cat.sh3f!/PluginFurnitureCatalog.properties")
    assert e.value.path == "cat.sh3f!/PluginFurnitureCatalog.properties"
    assert "line 2" in str(e.value)


def test_indexed_groups_fields_by_number_in_order():
    props = {"name": "catalog", "name#10": "b", "width#10": "3", "name#2": "a", "odd#x": "?"}
    assert indexed(props) == {2: {"name": "a"}, 10: {"name": "b", "width": "3"}}
