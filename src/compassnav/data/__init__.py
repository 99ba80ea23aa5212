"""Compass-Data: the GenData agent with backtracking, the sample schema, filters, the
sharded resumable writer, exports, teacher distillation and dataset statistics.

Submodules are imported on demand; ``import compassnav.data`` pulls in nothing heavy.
"""

GENERATOR_VERSION = "compassnav-gendata/0.6"
