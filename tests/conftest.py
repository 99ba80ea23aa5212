"""Suite-wide settings: property tests are derandomised so every run (and CI) checks the
same examples, and numba uses the thread layer that is fastest on these 2-core machines."""

from __future__ import annotations

import os

from hypothesis import settings

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

settings.register_profile("compassnav", derandomize=True, print_blob=True)
settings.load_profile("compassnav")
