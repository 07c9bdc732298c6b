# Two-command quick start: `make demo`, `make test`. Each target creates or refreshes .venv first.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.boresight-installed
PYTEST_ARGS ?=

.PHONY: install demo test test-fast bench accuracy lint format clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/boresight demo

# The whole suite, slow acceptance tests included (CI runs exactly this).
test: $(STAMP)
	$(BIN)/python -m pytest -n 2 $(PYTEST_ARGS)

# Everything but the tests marked slow.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m "not slow" $(PYTEST_ARGS)

# Full-pipeline Monte Carlo of the reference scenario (docs/accuracy.md; ~20 min on 2 cores).
accuracy: $(STAMP)
	$(BIN)/boresight study run studies/accuracy-reference.toml -o accuracy-results/reference --workers 2
	$(BIN)/boresight study report accuracy-results/reference

# transits of bench_scaling: make bench BENCH_MAX_K=20000 (docs/performance.md)
bench: BENCH_MAX_K ?= 500
bench: $(STAMP)
	$(BIN)/python benchmarks/run.py --max-k $(BENCH_MAX_K) --json bench-results/latest.json

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .ruff_cache .hypothesis bench-results accuracy-results
