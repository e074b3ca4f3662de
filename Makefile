# ctaf: two commands do all the set-up on a fresh machine.
#   make demo   create .venv, install, run Table I on the urban case study and print it
#   make test   create .venv, install, lint (ruff), run the whole test suite (slow tests included)
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo lint test test-fast bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,cluster]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/ctaf scenario check urban
	$(BIN)/ctaf experiment table1 --episodes 1000 --workers 2 --out out/table1

lint: $(STAMP)
	$(BIN)/ruff check .

test: $(STAMP) lint
	$(BIN)/python -m pytest -q

test-fast: $(STAMP) lint
	$(BIN)/python -m pytest -q -m "not slow"

bench: $(STAMP)
	$(BIN)/pip install --quiet -e '.[test,bench]'
	$(BIN)/python benchmarks/sim_throughput.py
	$(BIN)/python benchmarks/planner.py
	$(BIN)/python benchmarks/physics.py

clean:
	rm -rf $(VENV) out .pytest_cache
