# Two set-up commands for a fresh machine: `make demo` (main job) and `make test` (tests).
# Each creates .venv itself. torch==2.13.0 is pinned first so pip takes the CPU build from disk.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

$(BIN)/buds: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q "torch==2.13.0"
	$(BIN)/pip install -q -e ".[dev]"
	touch $(BIN)/buds

.PHONY: install demo test lint
install: $(BIN)/buds

demo: install
	$(BIN)/buds reproduce --task marker_cap --preset quick --out runs/reproduce

test: install
	$(BIN)/pytest -q

lint: install
	$(BIN)/ruff check src tests
