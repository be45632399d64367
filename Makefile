# The two commands of the README. Each does all the set-up on a fresh machine (a venv in .venv).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export HF_HUB_OFFLINE := 1

.PHONY: setup test quick reproduce bench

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

reproduce: setup  ## section IV: Table I, Fig. 7, Table II with both baselines (41-47 min on 2 Zen 5 cores; about 115 on 2 Zen 3 cores, estimated)
	$(BIN)/python reproduce.py --jobs 2

bench: setup  ## issue 12's benchmarks in turn, each printing its figures beside this CPU (2 minutes on 2 Zen 5 cores); make bench | tee bench.txt
	$(BIN)/python benchmarks/plan_speed.py
	$(BIN)/python benchmarks/plan_speed.py --no-fused-kernels
	[ -x benchmarks/.pusht-venv/bin/python ] || bash benchmarks/setup_pusht_venv.sh
	$(BIN)/python benchmarks/sim_speed.py
	$(BIN)/python benchmarks/train_speed.py
	$(BIN)/python benchmarks/train_speed.py --colour-jitter 0.2
	$(BIN)/python benchmarks/collect_speed.py
	$(BIN)/python benchmarks/scaling.py --out results/scaling/scaling_$$($(BIN)/python benchmarks/_machine.py).png
