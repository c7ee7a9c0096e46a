# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
# The virtualenv is created once; installs are idempotent (a stamp file tracks pyproject.toml).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# torch: pin the CPU wheel that lies on this machine's disk, so pip never pulls a CUDA build.
TORCH_SPEC ?= torch==2.13.0
export MUJOCO_GL ?= egl

.PHONY: venv demo test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q "$(TORCH_SPEC)"
	$(BIN)/python -m pip install -q -e ".[dev,ray,video]"
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/tdrl-mj demo

lint: $(STAMP)
	$(BIN)/ruff check tdrl_mj tests scripts

test: lint
	$(BIN)/python -m pytest -q -p no:cacheprovider

bench: $(STAMP)
	$(BIN)/tdrl-mj bench world

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
