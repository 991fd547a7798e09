# One command each for a new user on a fresh machine:
#   make evaluate   set up .venv and run the main job (the benchmark, vfl evaluate)
#   make test       set up .venv and run the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup evaluate test test-oldest test-rllib lint clean

setup: $(STAMP)

# torch first, pinned: an unpinned torch (or stable-baselines3[extra]) pulls a multi-GB CUDA build.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q "torch==2.13.0"
	$(BIN)/python -m pip install -q -e ".[train,render,dev]"
	touch $(STAMP)

# the shipped learned follower against the paper's controllers; tables on stdout, files in out/
evaluate: $(STAMP)
	$(BIN)/vfl evaluate --out out/evaluate --json out/evaluate/results.json \
		--csv out/evaluate/episodes.csv --summary-csv out/evaluate/summary.csv

# pytest exits 5 when it collects no test; that is not a failure of the command itself
test: $(STAMP)
	$(BIN)/python -m pytest; status=$$?; [ $$status -eq 0 ] || [ $$status -eq 5 ]

# the oldest gymnasium we support (the one Ray RLlib pins), in a venv of its own
OLD := .venv-gym122
test-oldest:
	$(PYTHON) -m venv $(OLD)
	$(OLD)/bin/python -m pip install -q --upgrade pip
	$(OLD)/bin/python -m pip install -q "torch==2.13.0"
	$(OLD)/bin/python -m pip install -q -e ".[train,render,dev]" "gymnasium==1.2.2"
	$(OLD)/bin/python -c "import gymnasium; assert gymnasium.__version__ == '1.2.2', gymnasium.__version__"
	$(OLD)/bin/python -m pytest tests/sim tests/envs tests/render tests/baselines

# the Ray RLlib backend (agents/rllib, tests/rllib) in a venv of its own: ray[rllib] pins gymnasium==1.2.2
RLLIB := .venv-rllib
RLLIB_STAMP := $(RLLIB)/.installed
$(RLLIB_STAMP): pyproject.toml
	$(PYTHON) -m venv $(RLLIB)
	$(RLLIB)/bin/python -m pip install -q --upgrade pip
	$(RLLIB)/bin/python -m pip install -q "torch==2.13.0"
	$(RLLIB)/bin/python -m pip install -q -e ".[train,dev,rllib]" "gymnasium==1.2.2"
	$(RLLIB)/bin/python -c "import gymnasium; assert gymnasium.__version__ == '1.2.2', gymnasium.__version__"
	touch $(RLLIB_STAMP)

test-rllib: $(RLLIB_STAMP)
	$(RLLIB)/bin/python -m pytest tests/rllib

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/codespell vfl_env baselines agents tests README.md docs

clean:
	rm -rf $(VENV) $(OLD) $(RLLIB) .pytest_cache .ruff_cache
