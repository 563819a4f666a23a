# Two set-up commands for a fresh machine: `make demo` (main job) and `make test` (tests).
# Each creates .venv itself. torch==2.13.0 is pinned first so pip takes the CPU build from disk; every other
# package is pinned by constraints.txt to the version the results were measured with.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

$(BIN)/buds: pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q "torch==2.13.0"
	$(BIN)/pip install -q -c constraints.txt -e ".[dev]"
	touch $(BIN)/buds

# The tests also need the cluster extra (Ray): tests/parallel starts a Ray cluster on this machine.
$(VENV)/.cluster: $(BIN)/buds
	$(BIN)/pip install -q -c constraints.txt -e ".[dev,cluster]"
	touch $@

.PHONY: install demo test lint lock
install: $(BIN)/buds

# Rewrite constraints.txt from the packages installed in .venv (after testing a new version of one).
lock: install
	{ echo "# Exact versions the README results and the test suite were run with (\`make lock\` rewrites it)."; \
	  echo "# torch==2.13.0 (its CPU build) is installed by the Makefile first."; \
	  $(BIN)/pip freeze --exclude-editable | grep -v -E '^(torch|-e )'; } > constraints.txt

demo: install
	$(BIN)/buds reproduce --task marker_cap --preset quick --out runs/reproduce

test: install $(VENV)/.cluster
	$(BIN)/pytest -q

lint: install
	$(BIN)/ruff check src tests
