# Two entry points (see README): `make run` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
SCENARIO ?= nlc_5ms

.PHONY: run test test-numerics test-fast lint venv sysdeps lock build validate docs bench clean

LOCK := requirements.lock
LOCK_TOOL := .lock-tool
UV_VERSION := 0.13.14

# The venv holds exactly the locked set (hash-checked), then the project itself without dependencies.
$(BIN)/.installed: $(LOCK) pyproject.toml
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --require-hashes --no-deps -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m pip check
	touch $@

venv: $(BIN)/.installed

# Main job: build the FMUs, co-simulate the default NLC cascade, write results/ (CSV, PNG, summary).
run: venv
	$(BIN)/pendubot build
	$(BIN)/pendubot validate
	$(BIN)/pendubot simulate $(SCENARIO) --mode fmu --out results

# Debian packages the tests use (scripts/ci-apt-*.sh): each installs what is missing, with sudo when not root;
# when it cannot, it says so in one line and the tests that need the packages skip.
sysdeps:
	@for script in scripts/ci-apt-*.sh; do bash "$$script"; done

# Lint and types first, then the whole test suite (it builds the FMUs it needs into a temporary folder),
# then the numerics tier again as it runs on other x86-64 CPUs (tests/numerics_variants.py).
test: lint sysdeps
	$(BIN)/python -m pytest -q
	$(BIN)/python tests/numerics_variants.py

# The numerics tier (-m numerics) under each CPU setting of tests/numerics_variants.py.
test-numerics: venv
	$(BIN)/python tests/numerics_variants.py

# The unit tier for the edit loop: no slow, real-time or network tests.
test-fast: venv
	$(BIN)/python -m pytest -q -m "not slow and not realtime and not network"

# ruff (lint, import order, format) on the whole tree, mypy on the three Python layers (pyproject.toml).
lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# Re-resolve the lock from pyproject.toml's ranges (every supported Python version, with hashes).
lock:
	$(PYTHON) -m venv $(LOCK_TOOL)
	$(LOCK_TOOL)/bin/python -m pip install --quiet uv==$(UV_VERSION)
	echo "setuptools>=70.1" | $(LOCK_TOOL)/bin/uv pip compile pyproject.toml - --extra test --universal \
		--generate-hashes --quiet -o $(LOCK)

build: venv
	$(BIN)/pendubot build

validate: build
	$(BIN)/pendubot validate

docs: venv
	$(BIN)/python -m pendubot.docs docs

bench: venv
	$(BIN)/python benchmarks/cosim_speed.py

clean:
	rm -rf fmus/*.fmu results .pytest_cache $(LOCK_TOOL)
