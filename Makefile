# The two quick-start commands: `make demo` and `make test`. Each creates the
# virtual environment it needs and installs everything into it.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test test-quick test-latest lock lint bench vectors clean vulkan chromium

# mypy over every package under the name it is installed as. Six folders install under other names
# (pyproject.toml's package-dir: spec/ as skillmotion_spec, composer/ as skillmotion_composer, ...), and mypy
# finds modules by folder name, so it reads them through a tree of links named as installed, made from that
# table (the one place the mapping is written). The studies (bench/studies, not installed) run as scripts, so
# they are checked as the top-level modules they run as.
TYPECHECK := build/typecheck
MAPPED = $(shell $(PYTHON) -c 'import tomllib; d = tomllib.load(open("pyproject.toml", "rb"))["tool"]["setuptools"]["package-dir"]; print(" ".join(f"{k}={v}" for k, v in d.items() if k))')
MYPY = mkdir -p $(TYPECHECK) && for m in $(MAPPED); do ln -sfn ../../$${m\#*=} $(TYPECHECK)/$${m%%=*}; done && \
  MYPYPATH=$(TYPECHECK) $(BIN)/mypy -p skillmotion_spec -p skillmotion_io -p skillmotion_composer -p skillmotion_runner \
  -p skillmotion_viewer -p skillmotion_sources -p skillmotion -p skillmotion_bench --exclude /studies/ --ignore-missing-imports && \
  MYPYPATH=$(TYPECHECK):bench/studies $(BIN)/mypy --explicit-package-bases bench/studies --ignore-missing-imports

# Everything installs from the hash-pinned lock (requirements/lock.txt, Python 3.11 on Linux x86_64), through
# uv, itself pinned by requirements/bootstrap.txt. torch is the CPU build (torch==2.13.0+cpu): uv looks for it
# in TORCH_FIND_LINKS, by default the folder pip's own configuration names (pip config get global.find-links);
# elsewhere pass UV_EXTRA_INDEX_URL set to PyTorch's CPU wheel index.
LOCK := requirements/lock.txt
TORCH_FIND_LINKS ?= $(shell $(PYTHON) -m pip config get global.find-links 2>/dev/null)
UV = $(BIN)/uv
UV_INSTALL = $(if $(strip $(TORCH_FIND_LINKS)),UV_FIND_LINKS="$(strip $(TORCH_FIND_LINKS))") $(UV) pip
LOCK_ARGS = pyproject.toml --extra all --extra dev --generate-hashes --python-version 3.11 \
  --python-platform x86_64-manylinux_2_28 --no-header

$(BIN)/.installed: pyproject.toml $(LOCK) requirements/bootstrap.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --require-hashes -r requirements/bootstrap.txt
	$(UV_INSTALL) sync --quiet --python $(BIN)/python --require-hashes $(LOCK)
	$(UV_INSTALL) install --quiet --python $(BIN)/python --no-deps -e .
	touch $@

# Regenerate the lock from pyproject.toml, keeping every pin that still satisfies it; to upgrade one package:
# make lock LOCK_UPGRADE='--upgrade-package mujoco'. Then `make test` reinstalls from it.
LOCK_UPGRADE ?=
lock: $(BIN)/.installed
	$(UV_INSTALL) compile $(LOCK_ARGS) $(LOCK_UPGRADE) -o $(LOCK)

# The suite against the newest versions pyproject.toml allows, in a venv of its own (not part of CI): upgrades
# are tried on purpose. Tests holding golden figures report under their own heading (tests/golden.py).
LATEST_VENV := .venv-latest
test-latest:
	$(PYTHON) -m venv $(LATEST_VENV)
	$(LATEST_VENV)/bin/python -m pip install --quiet --require-hashes -r requirements/bootstrap.txt
	$(if $(strip $(TORCH_FIND_LINKS)),UV_FIND_LINKS="$(strip $(TORCH_FIND_LINKS))") $(LATEST_VENV)/bin/uv pip \
	  compile $(LOCK_ARGS) --upgrade -o $(LATEST_VENV)/latest.txt
	$(if $(strip $(TORCH_FIND_LINKS)),UV_FIND_LINKS="$(strip $(TORCH_FIND_LINKS))") $(LATEST_VENV)/bin/uv pip \
	  sync --python $(LATEST_VENV)/bin/python --require-hashes $(LATEST_VENV)/latest.txt
	$(LATEST_VENV)/bin/uv pip install --python $(LATEST_VENV)/bin/python --no-deps -e .
	diff <(grep -E '^[A-Za-z0-9_.-]+==' $(LOCK)) <(grep -E '^[A-Za-z0-9_.-]+==' $(LATEST_VENV)/latest.txt) || true
	SKM_LATEST=1 $(LATEST_VENV)/bin/ruff check .
	$(subst $(BIN)/mypy,$(LATEST_VENV)/bin/mypy,$(MYPY))
	SKM_LATEST=1 $(LATEST_VENV)/bin/python -m pytest

demo: $(BIN)/.installed
	$(BIN)/skillmotion demo --out demo_out

# The viewer's picture tests render with Rerun's headless viewer on Mesa's software Vulkan driver.
# Installed when missing and possible (root, Debian); without it those tests skip with the reason.
vulkan:
	@dpkg -s mesa-vulkan-drivers libvulkan1 >/dev/null 2>&1 || \
	  { command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ] && \
	    (apt-get update -qq && apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null) || \
	    echo "note: mesa-vulkan-drivers/libvulkan1 not installed; headless screenshot tests will skip"; }

# The catalogue's browser tests drive Debian's Chromium headless (viewer/catalogue/headless.py).
# Installed when missing and possible (root, Debian); without it those tests skip with the reason.
chromium:
	@command -v chromium >/dev/null 2>&1 || \
	  { command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ] && \
	    (apt-get update -qq && apt-get install -y -qq chromium >/dev/null) || \
	    echo "note: chromium not installed; the catalogue's browser tests will skip"; }

test: $(BIN)/.installed vulkan chromium
	$(BIN)/ruff check .
	$(MYPY)
	$(BIN)/python -m pytest

# The quick check: everything but the tests that run MuJoCo episodes or real policies (marked slow).
test-quick: $(BIN)/.installed
	$(BIN)/python -m pytest -m "not slow"

lint: $(BIN)/.installed
	$(BIN)/ruff check .
	$(MYPY)

bench: $(BIN)/.installed
	$(BIN)/python bench/bench_io.py
	$(BIN)/python bench/bench_convert.py
	$(BIN)/python bench/bench_memory.py

vectors: $(BIN)/.installed
	$(BIN)/python spec/tools/generate_vectors.py

clean:
	rm -rf $(VENV) $(LATEST_VENV) demo_out bench/out .pytest_cache .ruff_cache
