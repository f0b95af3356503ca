# Two targets a newcomer needs: `make sim` (the main job) and `make test` (everything CI runs).
# Each creates .venv on first use with only Python 3.11 and make on the machine.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP_RUN := $(VENV)/.installed-run
STAMP_DEV := $(VENV)/.installed-dev
SLOPE ?= 20.6

.PHONY: sim test lint clean

$(BIN)/python:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found; install Python 3.11 or run 'make PYTHON=python3 ...'" >&2; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Two distributions: the drone (uamflight, the root) and the simulator (uamflight-sim in sim/, which brings
# pybullet); one pip call, so uamflight-sim's dependency on uamflight is the editable checkout.
$(STAMP_RUN): pyproject.toml sim/pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[plot]" -e "./sim"
	@touch $@

$(STAMP_DEV): pyproject.toml sim/pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev]" -e "./sim[cluster]"
	@touch $@ $(STAMP_RUN)

sim: $(STAMP_RUN)
	$(BIN)/uamflight sim --slope $(SLOPE)

lint: $(STAMP_DEV)
	$(BIN)/ruff check uamflight sim/uamflight_sim tests
	$(BIN)/ruff format --check uamflight sim/uamflight_sim tests
	$(BIN)/mypy uamflight sim/uamflight_sim
	$(BIN)/lint-imports

test: lint
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup -m "not alone"
	$(BIN)/python -m pytest -q -m alone

# The README's cheap figures (benches, one mission, the bad-input count) measured on this machine into
# docs/figures.md, with commit, host and load average; a few minutes. The campaigns are not run here.
.PHONY: figures
figures: $(STAMP_DEV)
	$(BIN)/python tools/figures.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
