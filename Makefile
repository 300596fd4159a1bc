# Two entry points: `make demo` (the main job on the default home) and `make test` (the whole suite, as CI runs it);
# `make check` is the fast loop while working: ruff and the unit tests but the slow ones.
# Test modules go to the two workers in file order, so the long integration modules start first.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

PYTEST := $(BIN)/python -m pytest -q -p no:cacheprovider -n 2 --dist loadscope --no-loadscope-reorder

.PHONY: demo test check lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[dev,cluster]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/iqa demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(PYTEST) --durations=25

check: $(STAMP)
	$(BIN)/ruff check .
	$(PYTEST) -m "not slow" tests/unit

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) runs
