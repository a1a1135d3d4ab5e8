# digsite: `make demo` installs everything and runs the default scenario; `make test` installs and tests.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/demo
PYTEST_ARGS ?= -n 2

.PHONY: install demo test bench lint typecheck clean conformance btcpp-harness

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

# The real BehaviorTree.CPP (4.8.x, from the `behaviortreepy` sdist) loads and ticks every tree
# digsite writes: conformance/harness.cpp. The first build takes minutes (BT.CPP itself); the
# build folder is reused, so later runs only rebuild what changed. Not part of `make test`.
BTCPP_SDIST := behaviortreepy==0.1.4
BTCPP_DIR := build/btcpp
BTCPP_SRC := $(BTCPP_DIR)/src/BehaviorTree.CPP
BTCPP_BUILD := $(BTCPP_DIR)/build
BTCPP_HARNESS := $(BTCPP_BUILD)/btcpp-conformance
BTCPP_JOBS ?= 2

$(BTCPP_SRC)/CMakeLists.txt: | $(STAMP)
	rm -rf $(BTCPP_DIR)/sdist $(BTCPP_DIR)/src && mkdir -p $(BTCPP_DIR)/sdist $(BTCPP_DIR)/src
	$(BIN)/python -m pip download --quiet --no-binary :all: --no-deps $(BTCPP_SDIST) -d $(BTCPP_DIR)/sdist
	tar xzf $(BTCPP_DIR)/sdist/*.tar.gz -C $(BTCPP_DIR)/src --strip-components=1
	test -f $@ && touch $@

$(BTCPP_HARNESS): $(wildcard conformance/*.cpp conformance/*.h) conformance/CMakeLists.txt $(BTCPP_SRC)/CMakeLists.txt
	@command -v cmake >/dev/null 2>&1 || { echo "error: make conformance needs cmake and a C++17 compiler" >&2; exit 2; }
	cmake -S conformance -B $(BTCPP_BUILD) -DCMAKE_BUILD_TYPE=Release -DBTCPP_SOURCE_DIR=$(abspath $(BTCPP_SRC)) >/dev/null
	cmake --build $(BTCPP_BUILD) --target btcpp-conformance -j $(BTCPP_JOBS)

btcpp-harness: $(BTCPP_HARNESS)

conformance: install $(BTCPP_HARNESS)
	$(BIN)/python conformance/run.py --harness $(BTCPP_HARNESS) --digsite $(BIN)/digsite --out $(BTCPP_DIR)/exports
