# Two entry points (README Quickstart): `make demo` runs the main job, `make test` the suite.
# Both create .venv on first use with the exact, tested package set (constraints.txt; pyproject.toml
# keeps compatible ranges for installing the library elsewhere). torch comes as the CPU wheel pip
# finds; on a CUDA machine install a CUDA build of the same torch version into .venv first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
export WARP_CACHE_PATH ?= $(CURDIR)/.warp-cache
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1
BENCHMARKS := raycast splat train voxel semantic selection data

$(VENV)/.installed: pyproject.toml setup.py constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt torch
	$(PY) -m pip install -q -c constraints.txt -e ".[test]"
	touch $@

.PHONY: install demo test bench bench-gpu
install: $(VENV)/.installed

demo: $(VENV)/.installed
	$(PY) -m experiments.nbv

test: $(VENV)/.installed
	$(PY) -m pytest -q tests

# Every benchmark at CPU sizes (--small); bench-gpu: at GPU sizes on cuda:0, figures recorded in
# benchmarks/RESULTS.md.
bench: $(VENV)/.installed
	set -e; for b in $(BENCHMARKS); do $(PY) -m benchmarks.bench_$$b --small; done

bench-gpu: $(VENV)/.installed
	set -e; for b in $(BENCHMARKS); do $(PY) -m benchmarks.bench_$$b --device cuda:0 --record; done
