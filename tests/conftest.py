"""Suite-wide settings: property tests are derandomised so every run (and CI) checks the
same examples, numba uses the thread layer that is fastest on these 2-core machines, and
the catalog models' disk cache is a fresh folder of this run (shared by the processes the
tests start), unless ``COMPASSNAV_CACHE_DIR`` already names one."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

from hypothesis import settings

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
if not os.environ.get("COMPASSNAV_CACHE_DIR"):
    _cache = tempfile.mkdtemp(prefix="compassnav-test-cache-")
    os.environ["COMPASSNAV_CACHE_DIR"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)

settings.register_profile("compassnav", derandomize=True, print_blob=True)
settings.load_profile("compassnav")
