# Two commands: `make demo` and `make test`. Both create .venv when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint typecheck pytest clean mutate

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/homing demo

lint: $(STAMP)
	$(BIN)/ruff check companion sim tests bench

typecheck: $(STAMP)
	$(BIN)/mypy --strict companion sim
	$(BIN)/mypy --strict -p bench.sitl

pytest: $(STAMP)
	$(BIN)/python -m pytest -q --durations=15

test: lint typecheck pytest

# Mutation testing (docs/testing.md), not part of `make test`: long, so niced, one child.
# MUTANTS narrows it, e.g. make mutate MUTANTS='companion.core.field.*'.
MUTANTS ?=
mutate: $(STAMP)
	HOMING_MUTATION=1 nice -n 19 $(BIN)/mutmut run --max-children 1 $(MUTANTS)
	$(BIN)/python tests/mutation/score.py

clean:
	rm -rf $(VENV)
