# stickslip: every target works from a fresh clone with only Python (>= 3.11), pip and make.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# the package with every extra: tests, linters, docs (make venv, make test, make docs, make lint)
STAMP := $(VENV)/.installed
# the package and what the demo needs: the [plot] extra (make demo)
DEMO_STAMP := $(VENV)/.installed-demo

.PHONY: venv demo test lint docs bench clean

venv: $(STAMP)

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[plot,control,distributed,test,dev,docs]"
	touch $(STAMP) $(DEMO_STAMP)

$(DEMO_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[plot]"
	touch $(DEMO_STAMP)

demo: $(DEMO_STAMP)
	$(BIN)/stickslip reproduce --out reproduce --force

lint: venv
	$(BIN)/ruff check src tests benchmarks examples docs/conf.py docs/build.py docs/_ext docs/tutorials
	$(BIN)/ruff format --check src tests benchmarks examples docs/conf.py docs/build.py docs/_ext docs/tutorials
	$(BIN)/mypy

# The site, tutorials executed, warnings as errors: docs/_build/html/index.html.
docs: venv
	$(BIN)/python docs/build.py

# lint, the docs build (so that pytest's summary is the last line CI reads), the test suite
test: lint
	$(BIN)/python docs/build.py
	$(BIN)/python -m pytest -q

bench: venv
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) reproduce build dist docs/_build src/*.egg-info .pytest_cache .mypy_cache .ruff_cache
