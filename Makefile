# Two commands set everything up (README, Quick start):
#   make run    install into .venv, then run the app's main job
#   make test   install into .venv (with the dev tools), then run every check and test
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: run test lint install install-dev benchmark clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

install: $(BIN)/python
	$(BIN)/pip install --quiet -e .

install-dev: $(BIN)/python
	$(BIN)/pip install --quiet -e ".[dev]"

# Until the web server exists, the main job renders every task scene from the
# participant's viewpoint into ./data/renders/.
run: install
	@for scene in $$($(BIN)/pointandgo scenes); do \
		$(BIN)/pointandgo render --scene $$scene --out data/renders/$$scene.png || exit 1; \
	done

lint: install-dev
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

test: lint
	$(BIN)/pytest

benchmark: install
	$(BIN)/python benchmarks/scene_step.py

clean:
	rm -rf $(VENV) data/renders .pytest_cache .mypy_cache .ruff_cache
