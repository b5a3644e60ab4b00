# The two quick-start commands: `make demo` and `make test`. Each creates the
# virtual environment it needs and installs everything into it.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test lint bench vectors clean vulkan

# mypy over every package under the name it is installed as: spec/ and bench/ install as
# skillmotion_spec and skillmotion_bench, so they are checked through links of those names.
TYPECHECK := build/typecheck
MYPY = mkdir -p $(TYPECHECK) && ln -sfn ../../spec $(TYPECHECK)/skillmotion_spec && \
  ln -sfn ../../bench $(TYPECHECK)/skillmotion_bench && \
  MYPYPATH=$(TYPECHECK) $(BIN)/mypy -p skillmotion_spec -p skillmotion_io -p composer -p runner -p viewer \
  -p sources -p skillmotion -p skillmotion_bench --ignore-missing-imports

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[all,dev]'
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
	$(MYPY)
	$(BIN)/python -m pytest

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
	rm -rf $(VENV) demo_out bench/out .pytest_cache .ruff_cache
