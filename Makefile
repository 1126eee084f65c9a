# roboreel: `make demo` runs the main job on the embedded default; `make test` passes the tests.
# Both create .venv when it is missing and install the project into it.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.roboreel-installed
DEMO_DIR ?= demo_out

export MUJOCO_GL ?= egl

.PHONY: all install test demo bench lint schemas clean

all: test

$(STAMP): pyproject.toml Makefile
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	# The CPU build of torch first: a plain `torch` requirement would pull a multi-GB CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev]'
	# Test data: LIBERO's 130 BDDL task files. --no-deps: the files alone, not robosuite and LIBERO's other needs.
	$(PY) -m pip install --quiet --no-deps libero==0.1.1
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

# The main job on the embedded default: record 50 scripted pick_place_cube demonstrations through the recorder (the
# robot in lock-step with the expert, as fast as both go; DART noise on what the robot executes, the expert's own
# commands kept as labels, so the policy sees the expert recover), index and check them, train the small-data BC-RNN
# recipe (learn/configs/bc_rnn_lowdim.yaml: one 256-unit LSTM, GMM head, 6,000 steps, the checkpoint chosen by
# selection rollouts, 10 per checkpoint here instead of 20 to keep the demo within 10 minutes) on them, evaluate it on 20 recorded rollouts, write rerun views of one demonstration and one
# rollout, re-simulate the demonstration.
DEMO_EPISODES ?= 50
DEMO_PERTURB ?= --perturb-position 0.003 --perturb-rotation 0.01 --perturb-correlation 0.5
demo: $(STAMP)
	rm -rf $(DEMO_DIR)
	$(VENV)/bin/reel record --task pick_place_cube --device scripted --episodes $(DEMO_EPISODES) $(DEMO_PERTURB) \
		--out $(DEMO_DIR)/demos
	$(VENV)/bin/reel ls $(DEMO_DIR)/demos
	$(VENV)/bin/reel log check $(DEMO_DIR)/demos/*.mcap | tail -1
	$(VENV)/bin/reel train --config learn/configs/bc_rnn_lowdim.yaml --set data=$(DEMO_DIR)/demos \
		--set out=$(DEMO_DIR)/run --set rollout.episodes=10
	$(VENV)/bin/reel eval $(DEMO_DIR)/run --task pick_place_cube --episodes 20 --seeds 0
	$(VENV)/bin/reel view $$(ls $(DEMO_DIR)/demos/*.mcap | head -1) -o $(DEMO_DIR)/demo.rrd | tail -1
	$(VENV)/bin/reel view $$(ls $(DEMO_DIR)/run/eval/pick_place_cube/seed-0/*.mcap | head -1) -o $(DEMO_DIR)/rollout.rrd | tail -1
	$(VENV)/bin/reel debug $$(ls $(DEMO_DIR)/demos/*.mcap | head -1) --resim | tail -1
	@echo "look at the results: $(VENV)/bin/rerun $(DEMO_DIR)/demo.rrd $(DEMO_DIR)/rollout.rrd $(DEMO_DIR)/run/train.rrd;" \
		"the loss curve: $(DEMO_DIR)/run/loss.png; the success table: $(DEMO_DIR)/run/eval/pick_place_cube.md"

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	$(PY) benchmarks/log_io.py
	$(PY) benchmarks/control.py
	$(PY) benchmarks/record.py
	$(PY) benchmarks/loop.py
	$(PY) benchmarks/skills.py
	$(PY) benchmarks/imitate.py

# ruff, then the import contracts of pyproject.toml (the layering of ARCHITECTURE.md).
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports --no-cache

schemas: $(STAMP)
	$(PY) -m roboreel.schemas.codegen

clean:
	rm -rf $(VENV) $(DEMO_DIR) build dist *.egg-info
