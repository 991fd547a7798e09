# One command each for a new user on a fresh machine:
#   make evaluate   set up .venv and run the main job (the benchmark, vfl evaluate)
#   make test       set up .venv and run the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup evaluate test test-quick test-nojit test-wheel test-oldest test-rllib test-clients lint clean

setup: $(STAMP)

# torch first, pinned: an unpinned torch (or stable-baselines3[extra]) pulls a multi-GB CUDA build.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q "torch==2.13.0"
	$(BIN)/python -m pip install -q -e ".[train,render,dev,stats,search]"
	touch $(STAMP)

# the shipped learned follower against the paper's controllers; tables on stdout, files in out/
evaluate: $(STAMP)
	$(BIN)/vfl evaluate --out out/evaluate --json out/evaluate/results.json \
		--csv out/evaluate/episodes.csv --summary-csv out/evaluate/summary.csv

# pytest exits 5 when it collects no test; that is not a failure of the command itself.  Every test, on
# every core (pytest-xdist, -n auto); test-quick leaves out the slow ones (training, subprocesses)
test: $(STAMP)
	$(BIN)/python -m pytest -n auto --dist worksteal; status=$$?; [ $$status -eq 0 ] || [ $$status -eq 5 ]

test-quick: $(STAMP)
	$(BIN)/python -m pytest -n auto --dist worksteal -m "not slow"; status=$$?; [ $$status -eq 0 ] || [ $$status -eq 5 ]

# the sim and env tests once more with the step kernel as plain Python (numba off): same results
test-nojit: $(STAMP)
	VFL_ENV_JIT=0 $(BIN)/python -m pytest -n auto tests/sim tests/envs

# the wheel, installed with the core dependencies only in a venv outside the checkout and run from there:
# the envs and the scripted baselines work; the default benchmark (it has the learned follower) says in
# one line which extra it needs
WHEEL_VENV ?= /tmp/vfl-wheel-venv
test-wheel: $(STAMP)
	rm -rf $(WHEEL_VENV) && mkdir -p $(WHEEL_VENV)/dist
	$(BIN)/python -m build --wheel --no-isolation --outdir $(WHEEL_VENV)/dist . > /dev/null
	$(PYTHON) -m venv $(WHEEL_VENV)
	$(WHEEL_VENV)/bin/python -m pip install -q $(WHEEL_VENV)/dist/*.whl
	cd $(WHEEL_VENV) && bin/vfl evaluate --policies observer observer-tuned --seeds 1 --noise 0 \
		--maneuvers paper --slots 1.5,1 --no-progress > evaluate.txt && grep -q "observer-tuned" evaluate.txt
	cd $(WHEEL_VENV) && bin/vfl evaluate --seeds 1 --noise 0 --no-progress > default.txt \
		&& grep -q "| pretrained |" default.txt
	cd $(WHEEL_VENV) && if bin/vfl train --total-timesteps 64 --save-dir run 2> error.txt; then exit 1; fi; \
		grep -q 'pip install "vfl-env\[train\]"' error.txt && test "$$(wc -l < error.txt)" -eq 1

# gymnasium 1.2.2, the oldest we support and the one Ray RLlib pins: one venv of its own serves both the
# env tests on that gymnasium (test-oldest) and the RLlib backend's tests (test-rllib)
RLLIB := .venv-rllib
RLLIB_STAMP := $(RLLIB)/.installed
$(RLLIB_STAMP): pyproject.toml
	$(PYTHON) -m venv $(RLLIB)
	$(RLLIB)/bin/python -m pip install -q --upgrade pip
	$(RLLIB)/bin/python -m pip install -q "torch==2.13.0"
	$(RLLIB)/bin/python -m pip install -q -e ".[train,render,dev,rllib]" "gymnasium==1.2.2"
	$(RLLIB)/bin/python -c "import gymnasium; assert gymnasium.__version__ == '1.2.2', gymnasium.__version__"
	touch $(RLLIB_STAMP)

test-oldest: $(RLLIB_STAMP)
	$(RLLIB)/bin/python -m pytest -n auto tests/sim tests/envs tests/render tests/baselines

test-rllib: $(RLLIB_STAMP)
	$(RLLIB)/bin/python -m pytest tests/rllib

# every client of tests/clients (TorchRL, BenchMARL, RL Zoo, sb3-contrib, SuperSuit), pinned, in a venv of
# its own; the torch check fails the build if a client pulled another torch
CLIENTS ?= .venv-clients
CLIENTS_STAMP := $(CLIENTS)/.installed
$(CLIENTS_STAMP): pyproject.toml tests/clients/requirements.txt
	$(PYTHON) -m venv $(CLIENTS)
	$(CLIENTS)/bin/python -m pip install -q --upgrade pip
	$(CLIENTS)/bin/python -m pip install -q "torch==2.13.0"
	$(CLIENTS)/bin/python -m pip install -q -e ".[train,render,dev]" -r tests/clients/requirements.txt
	$(CLIENTS)/bin/python -c "import torch; assert torch.__version__.split('+')[0] == '2.13.0', torch.__version__"
	touch $(CLIENTS_STAMP)

test-clients: $(CLIENTS_STAMP)
	$(CLIENTS)/bin/python -m pytest -n auto tests/clients

# Every generated number in README.md and docs/ (about half an hour on 2 cores; run it on a quiet
# machine). Its inputs are made by their own commands: the tuned baselines' settings by
# `vfl tune --policy observer|fl --seed 0 --budget 1000000`, the shipped follower as its model card says.
docs: docs-reproduce docs-evaluate docs-robustness docs-seeds docs-search docs-bench docs-readme docs-architecture

docs-reproduce: $(STAMP)
	$(BIN)/vfl reproduce --out docs/reproduce --json docs/reproduce/results.json --no-progress
	$(BIN)/python -m agents.tools.freshness stamp docs-reproduce

docs-evaluate: $(STAMP)
	$(BIN)/vfl evaluate --compare pretrained --against observer-tuned fl-tuned observer fl-speed fl-none \
		--json docs/benchmark/results.json --summary-csv docs/benchmark/summary.csv \
		--csv docs/benchmark/episodes.csv --out docs/benchmark --no-progress \
		--readme docs/benchmark/README.md agents/pretrained/MODEL_CARD.md > docs/benchmark/table.md
	$(BIN)/vfl evaluate --n-followers 3 --slots 1.5,1 1,-1 \
		--policies pretrained pretrained-formation observer-tuned observer fl-speed \
		--seeds 3 --json docs/benchmark/chain3/results.json --readme docs/benchmark/README.md \
		--readme-section chain3 --no-progress > docs/benchmark/chain3/table.md
	$(BIN)/vfl evaluate --n-followers 5 --slots 1.5,1 1,-1 \
		--policies pretrained pretrained-formation observer-tuned observer fl-speed \
		--seeds 3 --json docs/benchmark/chain5/results.json --readme docs/benchmark/README.md \
		--readme-section chain5 --no-progress > docs/benchmark/chain5/table.md
	mkdir -p docs/benchmark/offdist
	$(BIN)/vfl evaluate --policies pretrained observer-tuned observer --dt 0.1 --noise 0 3 --no-progress \
		--readme docs/benchmark/README.md --readme-section offdist > docs/benchmark/offdist/table.md
	$(BIN)/python -m agents.tools.freshness stamp docs-evaluate

# the reality gap (issue 19): every shipped policy, each keyword swept alone, common random numbers
ROBUSTNESS := docs/benchmark/robustness
docs-robustness: $(STAMP)
	$(BIN)/vfl evaluate --policies pretrained observer-tuned fl-tuned observer fl-speed observer-comp fl-comp \
		"ppo-dr=sb3:docs/learning/runs/seeds/ppo-dr-seed*" pretrained-ppo_lstm \
		"ppo-lstm-dr=sb3:docs/learning/runs/seeds/ppo_lstm-dr-seed*" \
		--slots 1.5,1 1,-1 --seeds 5 --noise 0 1 --dt 0.05 \
		--sweep latency_steps=0,1,2,3,4 --sweep actuator_tau=0,0.05,0.1,0.2,0.3 \
		--sweep slip_std=0,0.025,0.05,0.1 --sweep calibration_error=0,0.025,0.05,0.1 \
		--out $(ROBUSTNESS) --summary-csv $(ROBUSTNESS)/summary.csv \
		--readme $(ROBUSTNESS)/README.md --readme-section robustness --no-progress > $(ROBUSTNESS)/table.md
	$(BIN)/python -m agents.tools.freshness stamp docs-robustness

# the learned followers over training seeds (rliable): each committed run set of docs/learning/runs/seeds
# against the scripted baselines on the benchmark's held-out grid, on the in-distribution test (train:4:
# training-distribution leaders and slots no run used) and in chains of 3 and 5
SEEDS := docs/learning/seeds
SEED_RUNS := docs/learning/runs/seeds
SEED_SETS := "ppo=sb3:$(SEED_RUNS)/ppo-seed*" "ppo-lin2m=sb3:$(SEED_RUNS)/ppo-lin2m-seed*" \
	"ppo-search=sb3:$(SEED_RUNS)/ppo-search-seed*" "ppo-search3=sb3:$(SEED_RUNS)/ppo-search3-seed*" \
	"sac=sb3:$(SEED_RUNS)/sac-seed*" "td3=sb3:$(SEED_RUNS)/td3-seed*" \
	"td3-search3=sb3:$(SEED_RUNS)/td3-search3-seed*" "ppo-lstm=sb3:$(SEED_RUNS)/ppo_lstm-seed*" \
	"ppo-lstm-search3=sb3:$(SEED_RUNS)/ppo_lstm-search3-seed*" "ppo-form=sb3:$(SEED_RUNS)/ppo-form-seed*"
docs-seeds: $(STAMP)
	mkdir -p $(SEEDS) $(SEEDS)/in-distribution $(SEEDS)/chain3 $(SEEDS)/chain5
	$(BIN)/vfl evaluate --policies $(SEED_SETS) "ppo-best=sb3:$(SEED_RUNS)/ppo-seed*/best" \
		"ppo-dr=sb3:$(SEED_RUNS)/ppo-dr-seed*" pretrained observer observer-tuned fl-tuned \
		--summary-csv $(SEEDS)/summary.csv --out $(SEEDS) --readme docs/learning/README.md --readme-section seeds \
		--no-progress > $(SEEDS)/table.md
	$(BIN)/vfl evaluate --policies $(SEED_SETS) pretrained observer observer-tuned fl-tuned \
		--maneuvers train:4 --slots train:4 --summary-csv $(SEEDS)/in-distribution/summary.csv \
		--out $(SEEDS)/in-distribution --readme docs/learning/in-distribution.md --readme-section in_distribution \
		--no-progress > $(SEEDS)/in-distribution/table.md
	for n in 3 5; do $(BIN)/vfl evaluate --n-followers $$n --slots 1.5,1 1,-1 --seeds 3 \
		--policies $(SEED_SETS) pretrained observer observer-tuned fl-speed \
		--readme docs/learning/chains.md --readme-section chain$$n \
		--no-progress > $(SEEDS)/chain$$n/table.md || exit 1; done
	$(BIN)/python -m agents.tools.ship --card | $(BIN)/vfl readme agents/pretrained/MODEL_CARD.md shipped
	$(BIN)/python -m agents.tools.ship --validation "ppo=$(SEED_RUNS)/ppo-seed*" \
		"ppo-lin2m=$(SEED_RUNS)/ppo-lin2m-seed*" "ppo-search=$(SEED_RUNS)/ppo-search-seed*" \
		"ppo-search3=$(SEED_RUNS)/ppo-search3-seed*" \
		"sac=$(SEED_RUNS)/sac-seed*" "td3=$(SEED_RUNS)/td3-seed*" "td3-search3=$(SEED_RUNS)/td3-search3-seed*" \
		"ppo-lstm=$(SEED_RUNS)/ppo_lstm-seed*" \
		"ppo-lstm-search3=$(SEED_RUNS)/ppo_lstm-search3-seed*" "ppo-form=$(SEED_RUNS)/ppo-form-seed*" \
		"ppo-dr=$(SEED_RUNS)/ppo-dr-seed*" | $(BIN)/vfl readme docs/learning/README.md validation
	$(BIN)/python -m agents.tools.ship --validation "trial-0=$(SEED_RUNS)/ppo-search-seed[0-2]" \
		"trial-7=docs/learning/search/ppo/rescore/trial7-seed*" "trial-8=docs/learning/search/ppo/rescore/trial8-seed*" \
		"ppo=$(SEED_RUNS)/ppo-seed[0-2]" \
		| $(BIN)/vfl readme docs/learning/search.md rescore
	$(BIN)/python -m agents.tools.freshness stamp docs-seeds

# the hyperparameter studies (vfl search): each committed study folder's report (its trials, best first)
# into docs/learning/search.md's section search_<folder>; no training, seconds, so a study that gains
# trials is re-reported at once (a failed report prints nothing, and vfl readme refuses an empty body)
SEARCHES := ppo ppo3 sac3 td3_3 ppo_lstm3
docs-search: $(STAMP)
	for s in $(SEARCHES); do $(BIN)/vfl search --report docs/learning/search/$$s \
		| $(BIN)/vfl readme docs/learning/search.md search_$$s || exit 1; done
	$(BIN)/python -m agents.tools.freshness stamp docs-search

docs-bench: $(STAMP)
	$(BIN)/python -m pip install -q -e ".[bench]"  # the peers: mpe2, VMAS
	$(BIN)/vfl bench --repeats 5 --json docs/bench/results.json --table docs/bench/table.md \
		--plot docs/bench/cost_per_agent_step.png --no-progress
	$(BIN)/vfl bench --noise-std 0 --dropout 0 --sweep '' --ppo-steps 0 --evaluate none --threads '' --repeats 5 \
		--against docs/bench/results.json \
		--json docs/bench/results-noise-free.json --table docs/bench/table-noise-free.md --no-progress
	$(BIN)/python -m agents.tools.freshness stamp docs-bench

# the README's generated sections, from the files the commands above wrote
docs-readme: $(STAMP)
	sed -n '1,/^pretrained against/p' docs/benchmark/table.md | sed '$$d' | $(BIN)/vfl readme README.md evaluate
	$(BIN)/vfl readme docs/bench/README.md bench --from docs/bench/table.md
	$(BIN)/vfl readme docs/bench/README.md bench-noise-free --from docs/bench/table-noise-free.md
	$(BIN)/python -m agents.tools.freshness stamp docs-readme

# docs/architecture.md's picture: the package-level import graph, read from the code
docs-architecture: $(STAMP)
	$(BIN)/vfl architecture --out docs/architecture.png
	$(BIN)/python -m agents.tools.freshness stamp docs-architecture

# the docs site (MkDocs Material + mkdocstrings, the docs extra, installed once into .venv): every page of
# docs/, the env pages and the API reference from the docstrings, into site/ (git-ignored), any warning
# an error; it refuses env pages that differ from what the envs give now (make docs-envs rewrites them)
.PHONY: docs-site docs-envs
DOCS_STAMP := $(VENV)/.installed-docs
$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q -e ".[docs]"
	touch $(DOCS_STAMP)

docs-site: $(DOCS_STAMP)
	$(BIN)/python -m agents.tools.env_pages --check
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

# the env pages of the docs site (docs/envs/*.md), generated from the envs (tests/agents/tools/test_env_pages.py)
docs-envs: $(STAMP)
	$(BIN)/python -m agents.tools.env_pages

# ruff, codespell, and the import contracts of pyproject.toml [tool.importlinter] (layers, no cycles)
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/codespell vfl_env baselines agents tests README.md docs
	$(BIN)/lint-imports --no-cache

clean:
	rm -rf $(VENV) $(RLLIB) $(CLIENTS) .pytest_cache .ruff_cache
