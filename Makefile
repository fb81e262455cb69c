# Two commands: `make demo` and `make test`. Both build .venv from uv.lock, the lock file
# (every package, transitive ones too, at an exact version with its hashes), when it is
# missing or older than the lock; `make lock` refreshes the lock (docs/development.md).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
# uv itself is the one tool outside the lock: a venv of its own, pinned with hashes.
UVENV := .uv-tool
UV := $(UVENV)/bin/uv
export UV_PROJECT_ENVIRONMENT := $(abspath $(VENV))
export UV_PYTHON := $(PY)
export UV_PYTHON_DOWNLOADS := never
# Byte-compile every installed module at install time (uv does not by default; pip does). Where
# PYTHONDONTWRITEBYTECODE is set, as on CI, nothing is ever cached otherwise and every `homing`
# process compiles pymavlink's dialect again: about 1 s more CPU per process start.
export UV_COMPILE_BYTECODE := 1

.PHONY: demo test test-busy install install-demo install-compiled lint typecheck pytest clean mutate lock versions wheel-check

$(UV): .ci/uv-requirements.txt
	test -x $(UVENV)/bin/python || $(PY) -m venv $(UVENV)
	$(UVENV)/bin/python -m pip install --quiet --no-deps --require-hashes -r .ci/uv-requirements.txt
	touch $(UV)

# The test environment: the runtime, every extra and the test tools, exactly as locked.
$(VENV)/.test: $(UV) uv.lock pyproject.toml
	$(UV) sync --frozen --extra test
	rm -f $(VENV)/.demo
	touch $@

# The demo's: the runtime and the simulator's plots (no test toolchain).
$(VENV)/.demo: $(UV) uv.lock pyproject.toml
	$(UV) sync --frozen --extra sim
	rm -f $(VENV)/.test
	touch $@

install: $(VENV)/.test
# A test environment already holds the demo's: reuse it rather than strip it.
install-demo: $(if $(wildcard $(VENV)/.test),$(VENV)/.test,$(VENV)/.demo)

# Opt-in, not part of make test: the per-tick core compiled to C by mypyc (setup.py's list,
# docs/hardware.md "Compiled build"; a C compiler and the Python headers needed, ~1-2 min).
# The wheel a user would build (an isolated build, mypy and numpy fetched for it) replaces the
# editable install in .venv: `.venv/bin/homing` then runs compiled; `python -m pytest` in the
# checkout still imports the sources. `make install` puts the editable pure install back.
install-compiled: install
	rm -rf build dist/compiled  # setuptools' build/ would carry a stale extension into the wheel
	HOMING_MYPYC=1 $(UV) build --wheel --out-dir dist/compiled
	rm -rf build
	$(UV) pip install --python $(BIN)/python --no-deps --reinstall dist/compiled/homing-*.whl
	rm -f $(VENV)/.test $(VENV)/.demo

demo: install-demo
	$(BIN)/homing demo

versions: install
	@$(BIN)/python bench/versions.py

lint: install
	$(UV) lock --check
	$(BIN)/ruff check companion sim tests bench

typecheck: install
	$(BIN)/mypy --strict companion sim
	$(BIN)/mypy --strict -p bench.sitl

pytest: install
	$(BIN)/python -m pytest -q --durations=15 -n 2 --dist loadfile

test: lint typecheck pytest

# make test with every core kept busy by a loop beside it (a slow, loaded machine).
test-busy:
	bash .ci/busy-test

# The wheel outside the checkout (.ci/wheel-check): built, installed with the locked `sim`
# extra into a fresh venv in a temp dir, then --version, check and demo from a temp folder.
wheel-check: $(UV)
	.ci/wheel-check $(UV) $(PY)

# Refresh the lock to the newest versions the ranges in pyproject.toml allow (and uv's own
# pin), then run `make test` and commit uv.lock and .ci/uv-requirements.txt together.
lock: $(UV)
	$(UV) lock --upgrade
	echo 'uv' > $(UVENV)/uv.in
	$(UV) pip compile --quiet --universal --generate-hashes --upgrade --no-header $(UVENV)/uv.in \
	    -o $(UVENV)/uv.txt
	{ echo '# The one tool that is not in uv.lock: uv itself, pinned with its hashes (make lock refreshes it).'; \
	  cat $(UVENV)/uv.txt; } > .ci/uv-requirements.txt
	@echo 'lock refreshed: now run make test, then commit uv.lock and .ci/uv-requirements.txt'

# Mutation testing (docs/testing.md), not part of `make test`: long, so niced, one child.
# MUTANTS narrows it, e.g. make mutate MUTANTS='companion.core.field.*'.
MUTANTS ?=
mutate: install
	HOMING_MUTATION=1 nice -n 19 $(BIN)/mutmut run --max-children 1 $(MUTANTS)
	$(BIN)/python tests/mutation/score.py

clean:
	rm -rf $(VENV) $(UVENV)
