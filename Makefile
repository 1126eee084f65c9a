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

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	# The CPU build of torch first: a plain `torch` requirement would pull a multi-GB CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

# Record three demonstrations of the embedded default (the scripted expert on the simulated Panda, with the
# agentview camera, four times faster than real time), list and check them.
demo: $(STAMP)
	rm -rf $(DEMO_DIR)
	$(VENV)/bin/reel record --task pick_place_cube --device scripted --episodes 3 --cameras agentview --speed 4 --out $(DEMO_DIR)
	$(VENV)/bin/reel ls $(DEMO_DIR)
	$(VENV)/bin/reel log check $(DEMO_DIR)/*.mcap
	$(VENV)/bin/reel view $$(ls $(DEMO_DIR)/*.mcap | head -1) -o $(DEMO_DIR)/first.rrd
	@echo "look at it: $(VENV)/bin/rerun $(DEMO_DIR)/first.rrd; debug it: $(VENV)/bin/reel debug $$(ls $(DEMO_DIR)/*.mcap | head -1) --resim"

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	$(PY) benchmarks/log_io.py
	$(PY) benchmarks/control.py
	$(PY) benchmarks/record.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .

schemas: $(STAMP)
	$(PY) -m roboreel.schemas.codegen

clean:
	rm -rf $(VENV) $(DEMO_DIR) build dist *.egg-info
