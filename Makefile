# Two commands: `make demo` (the main job on the embedded default) and `make test`.
# Both create .venv and install what they need, Debian packages included when root.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TORCH_VERSION ?= 2.13.0
APT_PKGS := libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 fonts-dejavu-core chromium chromium-driver sweethome3d-furniture

export NUMBA_THREADING_LAYER ?= workqueue

.PHONY: demo test lint bench system-deps

system-deps:
	@missing=""; for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  else echo "warning: missing Debian packages:$$missing (run as root or install them)"; fi; fi

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory system-deps
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==$(TORCH_VERSION)  # pinned CPU wheel first: an unpinned torch pulls a CUDA build
	$(BIN)/pip install -q -e ".[dev,train,serve,ros]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/compassnav demo --out out/demo

test: $(STAMP)
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

bench: $(STAMP)
	$(BIN)/pip install -q -e ".[dev,bench]"
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done
