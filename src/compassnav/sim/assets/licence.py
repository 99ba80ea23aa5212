"""Licences of the furniture catalogs, read from the Debian copyright file.

Why from that file: Debian's ``copyright`` is machine-readable (DEP-5) and states one
licence per catalog (``Files: Scopia/*`` ... ``License: CC-BY-3.0``), which is what the
archives' own LICENSE.TXT say in prose. A short name we do not know is an error, never a
guess: a CC-BY model must not lose its attribution through a default.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from compassnav.sim.assets.errors import AssetError


@dataclass(frozen=True)
class Licence:
    """A licence as attribution lines name it; ``attribution`` says whether credit is owed."""

    spdx: str
    title: str
    url: str
    attribution: bool


LICENCES: dict[str, Licence] = {
    # Debian short name -> licence; SPDX ids as spdx.org spells them.
    "CC0": Licence("CC0-1.0", "CC0 1.0", "https://creativecommons.org/publicdomain/zero/1.0/", False),
    "CC-BY-3.0": Licence("CC-BY-3.0", "CC BY 3.0", "https://creativecommons.org/licenses/by/3.0/", True),
    "CC-BY-3.0-USA": Licence("CC-BY-3.0-US", "CC BY 3.0 US", "https://creativecommons.org/licenses/by/3.0/us/", True),
}


@dataclass(frozen=True)
class CatalogLicence:
    """One catalog's licence and copyright holder, from its ``Files: <stem>/*`` paragraph."""

    catalog: str
    licence: Licence
    copyright: str


def _paragraphs(text: str) -> list[dict[str, str]]:
    """DEP-5 paragraphs as field -> value; continuation lines (leading blank) are joined
    to their field with newlines, ``.`` lines (blank lines inside a field) dropped."""
    out: list[dict[str, str]] = []
    fields: dict[str, str] = {}
    last: str | None = None
    for line in text.splitlines():
        if not line.strip():
            if fields:
                out.append(fields)
            fields, last = {}, None
        elif line[0] in " \t":
            if last is not None and line.strip() != ".":
                fields[last] += "\n" + line.strip()
        elif ":" in line:
            last, value = line.split(":", 1)
            fields[last] = value.strip()
    if fields:
        out.append(fields)
    return out


def read_catalog_licences(path: Path) -> dict[str, CatalogLicence]:
    """Catalog stem (``Scopia``) -> its licence, from a DEP-5 copyright file."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise AssetError(str(path), f"cannot read the copyright file ({e.strerror or e})") from e
    except UnicodeDecodeError as e:
        raise AssetError(str(path), f"copyright file is not UTF-8 ({e.reason})") from e
    out: dict[str, CatalogLicence] = {}
    for para in _paragraphs(text):
        files, short = para.get("Files"), para.get("License")
        if files is None or short is None:
            continue
        short = short.split("\n", 1)[0].strip()
        for pattern in files.split():
            stem = pattern.split("/", 1)[0]
            if stem == "debian" or not pattern.endswith("/*"):
                continue
            if short not in LICENCES:
                raise AssetError(str(path), f"unknown licence {short!r} for {pattern}")
            holder = " ".join(part.strip() for part in para.get("Copyright", "").split("\n"))
            out[stem] = CatalogLicence(stem, LICENCES[short], holder)
    return out
