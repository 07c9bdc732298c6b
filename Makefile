# Two-command quick start: `make demo`, `make test`. Each target creates or refreshes .venv first.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.boresight-installed
PYTEST_ARGS ?=

.PHONY: install demo test test-fast test-campaigns bench accuracy lint format clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/boresight demo

# The whole suite, slow acceptance tests included, the multi-seed campaigns left to
# test-campaigns (CI runs exactly this).
test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m "not campaign" $(PYTEST_ARGS)

# The multi-seed acceptance campaigns alone (tens of minutes on 2 cores; their numbers are in docs/).
test-campaigns: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m campaign $(PYTEST_ARGS)

# Everything but the tests marked slow or campaign.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m "not slow and not campaign" $(PYTEST_ARGS)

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
