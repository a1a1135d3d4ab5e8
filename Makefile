# digsite: `make demo` installs everything and runs the default scenario; `make test` installs and tests.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/demo
PYTEST_ARGS ?= -n 2

.PHONY: install demo test bench lint typecheck clean

install: $(STAMP)

PLUGIN := tests/plugins/digsite_example_plugin

$(STAMP): pyproject.toml $(PLUGIN)/pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found; digsite needs Python 3.11 (set PYTHON=...)" >&2; exit 2; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[all,dev]' --config-settings editable_mode=compat
	# the example plugin the tests load through its digsite.nodes entry point (docs/extending.md)
	$(BIN)/python -m pip install --quiet --no-deps -e $(PLUGIN) --config-settings editable_mode=compat
	touch $(STAMP)

demo: install
	$(BIN)/digsite demo --out $(OUT)

test: install
	$(BIN)/python -m pytest $(PYTEST_ARGS)

bench: install
	$(BIN)/digsite bench

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache .hypothesis
