# Two entry points (README Quickstart): `make demo` runs the main job, `make test` the suite.
# Both create .venv on first use. torch is pinned to the CPU wheel that pip finds locally;
# on a CUDA machine install a CUDA torch build of the same version into .venv first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
export WARP_CACHE_PATH ?= $(CURDIR)/.warp-cache
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e ".[test]"
	touch $@

.PHONY: install demo test bench
install: $(VENV)/.installed

demo: $(VENV)/.installed
	$(PY) -m experiments.nbv

test: $(VENV)/.installed
	$(PY) -m pytest -q tests

bench: $(VENV)/.installed
	$(PY) -m benchmarks.run_all
