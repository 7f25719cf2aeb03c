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

RLLIB_VENV := .venv-rllib
RLLIB_PY := $(RLLIB_VENV)/bin/python
RLLIB_STAMP := $(RLLIB_VENV)/.installed

.PHONY: install demo test lint bench rllib clean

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
	$(PY) -m ruff check epizoo eval train tests bench examples
	$(PY) -m pytest -n 2 -p no:cacheprovider

lint: $(STAMP)
	$(PY) -m ruff check --fix epizoo eval train tests bench examples

bench: $(STAMP)
	$(PY) bench/throughput.py

# RLlib in its own venv: ray[rllib] 2.61.0 pins gymnasium==1.2.2 (the main venv has a newer
# one); epizoo installs beside it, and pip check proves the set is consistent.
$(RLLIB_STAMP): pyproject.toml
	$(PYTHON) -m venv $(RLLIB_VENV)
	$(RLLIB_PY) -m pip install -q --upgrade pip
	$(RLLIB_PY) -m pip install -q "torch==$(TORCH)"
	$(RLLIB_PY) -m pip install -q -e ".[rllib]"
	$(RLLIB_PY) -m pip check
	touch $(RLLIB_STAMP)

rllib: $(RLLIB_STAMP)
	$(RLLIB_PY) -c "import epizoo, gymnasium, pettingzoo, ray; print('epizoo', epizoo.__version__, \
	'gymnasium', gymnasium.__version__, 'pettingzoo', pettingzoo.__version__, 'ray', ray.__version__)"
	$(RLLIB_PY) examples/rllib_ppo.py --preset laptop --iterations 1

clean:
	rm -rf $(VENV) $(RLLIB_VENV) demo.gif .pytest_cache .hypothesis
