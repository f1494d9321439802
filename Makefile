# The two commands of the README: `make demo` (the evaluation table) and `make test`.
# Everything is installed into .venv; torch's CPU build (2.13.0) goes in first so that pip does not
# pull a multi-GB CUDA build for stable-baselines3 / rsl-rl-lib.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# controller math is small matrices: BLAS threads fighting over the cores are much slower
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: install gl test demo lint bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install torch==2.13.0
	$(BIN)/python -m pip install -e ".[dev]"
	touch $@

install: $(VENV)/.installed gl

# Offscreen rendering needs an EGL library (Mesa); install it where we can, else rendering tests skip.
gl:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1'; then \
	  if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	    apt-get update -qq && apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri libgl1; \
	  else echo "warning: libEGL not found and cannot install it: offscreen rendering tests will skip"; fi; \
	fi

test: install
	$(BIN)/python -m pytest -q

# a fresh run each time (eval itself resumes an interrupted run from results.jsonl)
demo: install
	rm -rf runs/demo
	$(BIN)/locobench eval --robot quadruped biped --controller all --episodes 1 --out runs/demo

lint: install
	$(BIN)/ruff check .

bench: install
	$(BIN)/locobench bench --out runs/bench.md

clean:
	rm -rf $(VENV) runs .pytest_cache
