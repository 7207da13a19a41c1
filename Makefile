# Two entry points (see README): `make run` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
SCENARIO ?= nlc_5ms

.PHONY: run test lint venv build validate docs bench clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

venv: $(BIN)/.installed

# Main job: build the FMUs, co-simulate the default NLC cascade, write results/ (CSV, PNG, summary).
run: venv
	$(BIN)/pendubot build
	$(BIN)/pendubot validate
	$(BIN)/pendubot simulate $(SCENARIO) --mode fmu --out results

# Lint and types first, then the whole test suite (it builds the FMUs it needs into a temporary folder).
test: lint
	$(BIN)/python -m pytest -q

# ruff on the whole tree, mypy on the block core (configuration in pyproject.toml).
lint: venv
	$(BIN)/ruff check .
	$(BIN)/mypy

build: venv
	$(BIN)/pendubot build

validate: build
	$(BIN)/pendubot validate

docs: venv
	$(BIN)/python -m pendubot.docs docs

bench: venv
	$(BIN)/python benchmarks/cosim_speed.py

clean:
	rm -rf fmus/*.fmu results .pytest_cache
