# Quickstart: `make demo` and `make test`. Both create .venv and install what they need.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
TORCH ?= 2.13.0
TORCHRL ?= 0.15.0
TENSORDICT ?= 0.15.7
export OMP_NUM_THREADS ?= 1
export SDL_VIDEODRIVER ?= dummy
export SDL_AUDIODRIVER ?= dummy

.PHONY: install demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch first and pinned: an unpinned torch would pull a multi-GB CUDA build.
	$(PY) -m pip install -q "torch==$(TORCH)"
	$(PY) -m pip install -q "torch==$(TORCH)" "torchrl==$(TORCHRL)" "tensordict==$(TENSORDICT)"
	$(PY) -m pip install -q -e ".[dev,render,bench,dist,train]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(PY) -m epizoo.demo --out demo.gif

test: $(STAMP)
	$(PY) -m ruff check epizoo eval train tests bench
	$(PY) -m pytest -n 2 -p no:cacheprovider

lint: $(STAMP)
	$(PY) -m ruff check --fix epizoo eval train tests bench

bench: $(STAMP)
	$(PY) bench/throughput.py

clean:
	rm -rf $(VENV) demo.gif .pytest_cache .hypothesis
