"""Where the furniture catalogs are installed.

Why a config: the Debian package ``sweethome3d-furniture`` puts its ``.sh3f`` archives and
its machine-readable copyright file in fixed places, but tests and other distributions
point elsewhere; a typed field keeps those paths out of function signatures.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from compassnav.config import StrictModel

DEBIAN_CATALOG_DIR = Path("/usr/share/sweethome3d/furniture")
"""Where Debian's ``sweethome3d-furniture`` installs the ``.sh3f`` catalogs."""

DEBIAN_COPYRIGHT_FILE = Path("/usr/share/doc/sweethome3d-furniture/copyright")
"""The package's DEP-5 copyright file: one ``Files: <Catalog>/*`` paragraph per catalog."""


class AssetConfig(StrictModel):
    """The installed furniture catalogs (issue 19: Sweet Home 3D's, from Debian)."""

    catalog_dir: Path = Field(DEBIAN_CATALOG_DIR, description="folder holding the *.sh3f catalogs")
    copyright_file: Path = Field(
        DEBIAN_COPYRIGHT_FILE, description="DEP-5 copyright file giving each catalog's licence"
    )
