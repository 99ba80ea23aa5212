"""Small synthetic Sweet Home 3D catalogs for the asset tests, built in a temp folder.

Why our own: the bad-input cases (truncated archive, missing texture, broken OBJ) need
archives we can break on purpose, and the geometry checks need a model whose every
coordinate is known. The model is a box in Sweet Home 3D's y-up frame, deliberately
not at the origin and not in catalog units, with a marker face at its front (+z).
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from PIL import Image

# A box x in [2, 6], y in [1, 3], z in [-1, 1] (OBJ units), uv over the front face.
BOX_OBJ = """mtllib box.mtl
v 2 1 -1
v 6 1 -1
v 6 3 -1
v 2 3 -1
v 2 1 1
v 6 1 1
v 6 3 1
v 2 3 1
vt 0.1 0.5
vt 0.9 0.5
vt 0.9 0.9
vt 0.1 0.9
usemtl front
f 5/1 6/2 7/3
f 5/1 7/3 8/4
usemtl body
f 1 4 3
f 1 3 2
f 1 2 6
f 1 6 5
f 4 8 7
f 4 7 3
f 2 3 7
f 2 7 6
f 1 5 8
f 1 8 4
"""

BOX_MTL = """newmtl front
Kd 0.8 0.8 0.8
d 1.0
map_Kd front.png

newmtl body
Kd 0.5 0.25 0.0
d 1.0
"""

COPYRIGHT = """Format: https://www.debian.org/doc/packaging-manuals/copyright-format/1.0/
Upstream-Name: test catalogs

Files: Alpha/*
Copyright: 2020, Alpha Maker
License: CC-BY-3.0

Files: Beta/*
Copyright: 2021, Beta Maker
           and friends
License: CC0

Files: debian/*
Copyright: 2022, Packager
License: CC-BY-3.0

License: CC-BY-3.0
 Creative Commons Attribution 3.0
 .
 (text)
"""


def two_tone_png() -> bytes:
    """8x8: left half red, right half blue (so uv u < 0.5 is red)."""
    image = Image.new("RGB", (8, 8), (0, 0, 255))
    for x in range(4):
        for y in range(8):
            image.putpixel((x, y), (255, 0, 0))
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    return buf.getvalue()


@dataclass
class Piece:
    """One catalog entry; ``fields`` override or add ``key#N`` values."""

    name: str = "Box"
    width: str = "80"
    depth: str = "40"
    height: str = "100"
    folder: str = "box"
    fields: dict[str, str] = field(default_factory=dict)

    def properties(self, n: int, stem: str) -> str:
        values = {"id": f"{stem}#{self.folder}{n}", "name": self.name, "category": "Bathroom",
                  "model": f"/{self.folder}/box.obj", "width": self.width, "depth": self.depth,
                  "height": self.height, "creator": "Jane Doe", "doorOrWindow": "false",
                  "movable": "true", "multiPartModel": "true"}  # fmt: skip
        values.update(self.fields)
        return "".join(f"{k}#{n}={v}\n" for k, v in values.items() if v is not None)


def write_sh3f(path: Path, pieces: list[Piece], files: dict[str, bytes] | None = None,
               properties: bytes | None = None) -> Path:  # fmt: skip
    """An archive with ``pieces`` described and, unless ``files`` says otherwise, each
    piece's folder holding box.obj, box.mtl and front.png."""
    content: dict[str, bytes] = {}
    for p in pieces:
        content.setdefault(f"{p.folder}/box.obj", BOX_OBJ.encode())
        content.setdefault(f"{p.folder}/box.mtl", BOX_MTL.encode())
        content.setdefault(f"{p.folder}/front.png", two_tone_png())
    for name, data in (files or {}).items():
        if data is None:
            content.pop(name, None)
        else:
            content[name] = data
    if properties is None:
        text = f"# test catalog\nid=Test#{path.stem}\nname={path.stem} catalog\nversion=1.0\n\n"
        text += "".join(p.properties(n, path.stem) + "\n" for n, p in enumerate(pieces, start=1))
        properties = text.encode("latin-1")
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("PluginFurnitureCatalog.properties", properties)
        for name, data in content.items():
            z.writestr(name, data)
    return path


def make_install(root: Path, alpha: list[Piece] | None = None, beta: list[Piece] | None = None) -> tuple[Path, Path]:
    """A catalog folder with Alpha.sh3f (CC BY) and Beta.sh3f (CC0) and a copyright file."""
    folder = root / "furniture"
    folder.mkdir(parents=True, exist_ok=True)
    write_sh3f(folder / "Alpha.sh3f", alpha if alpha is not None else [Piece()])
    write_sh3f(folder / "Beta.sh3f", beta if beta is not None else [Piece(name="Other box", folder="other")])
    copyright_file = root / "copyright"
    copyright_file.write_text(COPYRIGHT, encoding="utf-8")
    return folder, copyright_file
