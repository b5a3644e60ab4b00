# The two quick-start commands: `make demo` and `make test`. Each creates the
# virtual environment it needs and installs everything into it.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test lint bench vectors clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/skillmotion demo --out demo_out

test: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/mypy skillmotion_io --ignore-missing-imports
	$(BIN)/python -m pytest

lint: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/mypy skillmotion_io --ignore-missing-imports

bench: $(BIN)/.installed
	$(BIN)/python bench/bench_io.py
	$(BIN)/python bench/bench_convert.py

vectors: $(BIN)/.installed
	$(BIN)/python spec/tools/generate_vectors.py

clean:
	rm -rf $(VENV) demo_out bench/out .pytest_cache .ruff_cache
