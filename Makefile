# `make reproduce` and `make test` each create .venv and install pamjax into it first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: reproduce test lint bench notebooks clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

reproduce: $(STAMP)
	$(BIN)/pamjax reproduce --out results/paper --overwrite

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check pamjax tests benchmarks
	$(BIN)/ruff format --check pamjax tests benchmarks

# nbclient and ipykernel come with the dev extras that $(STAMP) installs.
notebooks: $(STAMP)
	$(BIN)/python notebooks/_run.py results/notebooks

bench: $(STAMP)
	$(BIN)/python -m benchmarks

clean:
	rm -rf $(VENV) results build *.egg-info
