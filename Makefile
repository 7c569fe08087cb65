# The two commands: `make demo` (the main job) and `make test` (the whole suite).
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl

.PHONY: demo test setup lint bench containers containers-test

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	@VENV=$(VENV) scripts/setup.sh

setup: $(VENV)/.installed

demo: $(VENV)/.installed
	$(VENV)/bin/intentreact demo

test: $(VENV)/.installed
	$(PY) -m pytest tests -q

lint: $(VENV)/.installed
	$(VENV)/bin/ruff check shared services training evaluation intentreact tests bench
	$(VENV)/bin/ruff format --check shared services training evaluation intentreact tests bench

bench: $(VENV)/.installed
	$(PY) bench/transport.py

containers:  # every image in podman, without a registry (docs/containers.md)
	scripts/containers.sh build

containers-test: $(VENV)/.installed
	PY=$(PY) scripts/containers.sh test
