# The two quick-start commands: `make demo` and `make test`. Each creates the
# virtual environment it needs and installs everything into it.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test lint bench vectors clean vulkan

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/skillmotion demo --out demo_out

# The viewer's picture tests render with Rerun's headless viewer on Mesa's software Vulkan driver.
# Installed when missing and possible (root, Debian); without it those tests skip with the reason.
vulkan:
	@dpkg -s mesa-vulkan-drivers libvulkan1 >/dev/null 2>&1 || \
	  { command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ] && \
	    (apt-get update -qq && apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null) || \
	    echo "note: mesa-vulkan-drivers/libvulkan1 not installed; headless screenshot tests will skip"; }

test: $(BIN)/.installed vulkan
	$(BIN)/ruff check .
	$(BIN)/mypy skillmotion_io composer runner sources skillmotion viewer --ignore-missing-imports
	$(BIN)/python -m pytest

lint: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/mypy skillmotion_io composer runner sources skillmotion viewer --ignore-missing-imports

bench: $(BIN)/.installed
	$(BIN)/python bench/bench_io.py
	$(BIN)/python bench/bench_convert.py
	$(BIN)/python bench/bench_memory.py

vectors: $(BIN)/.installed
	$(BIN)/python spec/tools/generate_vectors.py

clean:
	rm -rf $(VENV) demo_out bench/out .pytest_cache .ruff_cache
