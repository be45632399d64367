# The two commands of the README. Each does all the set-up on a fresh machine (a venv in .venv).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export HF_HUB_OFFLINE := 1

.PHONY: setup test quick reproduce

$(BIN)/.installed: requirements.txt pyproject.toml plugins/lerobot_robot_land_jackal/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e . -e plugins/lerobot_robot_land_jackal  # nothing new downloads
	touch $@

setup: $(BIN)/.installed

test: setup  ## the tests (CPU, offline)
	$(BIN)/python -m pytest -q tests

quick: setup  ## the quick sim pipeline, end to end
	$(BIN)/python algorithm1.py --quick

reproduce: setup  ## section IV: Table I, Fig. 7, Table II with both baselines (41 min on 2 Zen 5 cores; about 115 on 2 Zen 3 cores, estimated)
	$(BIN)/python reproduce.py --jobs 2
