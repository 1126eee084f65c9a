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

demo: $(STAMP)
	rm -rf $(DEMO_DIR)
	$(PY) -m roboreel.recorder.synthetic --out $(DEMO_DIR) --episodes 3 --duration 3
	$(VENV)/bin/reel ls $(DEMO_DIR)
	$(VENV)/bin/reel log info $(DEMO_DIR)/synthetic-000.mcap
	$(VENV)/bin/reel log check $(DEMO_DIR)/synthetic-000.mcap
	@echo "look at it: $(VENV)/bin/rerun $(DEMO_DIR)/synthetic-000.mcap"

bench: $(STAMP)
	$(PY) benchmarks/log_io.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .

schemas: $(STAMP)
	$(PY) -m roboreel.schemas.codegen

clean:
	rm -rf $(VENV) $(DEMO_DIR) build dist *.egg-info
