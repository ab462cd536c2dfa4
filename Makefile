# `make reproduce` and `make test` each create .venv and install pamjax into it first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: reproduce readings-record test test-fast lint bench notebooks clean

# The suite over every core (pytest-xdist); the modules that share an emulator, QEMU, the report or
# another expensive module fixture each stay on one worker, and the workers and the processes the
# tests start share one compilation cache, kept between runs in .jaxcache/ (tests/conftest.py).
PYTEST := $(BIN)/python -m pytest -q -n auto --dist loadgroup

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

reproduce: $(STAMP)
	$(BIN)/pamjax reproduce --out results/paper --overwrite

# The stored evaluation `pamjax reproduce` quotes (every reading; rewrite it after changing the
# model, the optimisers or the readings: tests/test_readings_record.py says when it is stale).
readings-record: $(STAMP)
	$(BIN)/pamjax readings --record pamjax/presets/readings_record.json

# The README's own-muscle workflow records on an emulated rig in real time: it runs after the rest,
# its recordings beside the two busy processes it starts (a loaded host of known load; the
# parallel suite's own load is unbounded, and at load ~20 on 2 cores a recording stalled past its
# 1 s watchdog).
test: $(STAMP)
	$(PYTEST) --ignore=tests/test_identify_workflow.py
	$(BIN)/python -m pytest -q tests/test_identify_workflow.py

# The edit loop: every test but the slow ones (the end-to-end modules of tests/conftest.py:
# emulators, QEMU, the rehost, firmware builds, notebooks, the report; and single tests that run a
# whole fit or study, marked where they are).
test-fast: $(STAMP)
	$(PYTEST) -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check pamjax tests benchmarks
	$(BIN)/ruff format --check pamjax tests benchmarks

# nbclient and ipykernel come with the dev extras that $(STAMP) installs.
notebooks: $(STAMP)
	$(BIN)/python notebooks/_run.py results/notebooks

bench: $(STAMP)
	$(BIN)/python -m benchmarks

clean:
	rm -rf $(VENV) results build .jaxcache *.egg-info
