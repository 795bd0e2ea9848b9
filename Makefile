# radarfly: the two commands are `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-test

.PHONY: demo test lint bench clean venv system-packages golden docs

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(VENV)/.installed-demo: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e ".[report]"
	touch $@

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e ".[all]"
	touch $@

venv: $(STAMP)

demo: $(VENV)/.installed-demo
	$(BIN)/radarfly fly scenarios/ridge.toml --out out/ridge
	@echo "report: $(CURDIR)/out/ridge/report.html"

system-packages:
	scripts/install-system-packages

test: $(STAMP) system-packages
	$(BIN)/python -m pytest -q

# the golden-flight reference of tests/test_golden.py, after a deliberate change of behaviour
golden: $(STAMP)
	$(BIN)/python -m tests.golden

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/mypy

# the documentation site, offline, into site/ (any warning fails the build)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

# every benchmark writes benchmarks/results/<name>.json; docs/BENCHMARKS.md is rendered from them
bench: $(STAMP)
	for b in benchmarks/[a-z]*.py; do [ $$b = benchmarks/render.py ] || $(BIN)/python $$b || exit 1; done
	$(BIN)/python benchmarks/tracking.py --lag
	$(BIN)/python benchmarks/tracking.py --sidestep
	$(BIN)/python benchmarks/planner.py --replanning
	$(BIN)/python benchmarks/render.py

clean:
	rm -rf $(VENV) out site .pytest_cache .mypy_cache .ruff_cache
