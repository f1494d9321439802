# The two commands of the README: `make demo` (the evaluation table) and `make test`.
# Everything is installed into .venv; torch's CPU build (2.13.0) goes in first so that pip does not
# pull a multi-GB CUDA build for stable-baselines3 / rsl-rl-lib. Dependencies are installed at the
# exact versions CI passed with (constraints.txt); `make test-latest` tries the newest that
# pyproject.toml allows and `make test-lowest` its lower bounds, each in a fresh venv of its own.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
TORCH := torch==2.13.0
# controller math is small matrices: BLAS threads fighting over the cores are much slower
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: install gl browser test demo lint bench clean test-latest test-lowest lock

# pip installs exactly the pinned versions into .venv (replacing others already there)
$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -c constraints.txt --upgrade pip
	$(BIN)/python -m pip install $(TORCH)
	$(BIN)/python -m pip install -c constraints.txt -e ".[dev,onnx]"
	touch $@

install: $(VENV)/.installed gl browser

# Offscreen rendering needs an EGL library (Mesa); install it where we can, else rendering tests skip.
gl:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1'; then \
	  if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	    apt-get update -qq && apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri libgl1; \
	  else echo "warning: libEGL not found and cannot install it: offscreen rendering tests will skip"; fi; \
	fi

# The report test opens report.html in a real headless Chromium; install Debian's where we can, else it skips.
browser:
	@if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1; then \
	  if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	    apt-get install -y -qq --no-install-recommends chromium >/dev/null 2>&1 \
	      || { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium; } \
	      || echo "warning: could not install chromium: the report rendering test will skip"; \
	  else echo "warning: chromium not found and cannot install it: the report rendering test will skip"; fi; \
	fi

test: install
	$(BIN)/python -m pytest -q

# the quick benchmark (one seed, coarse envelopes and ladders, every controller on the three robots) and
# its report, runs/demo/report.html; a fresh run each time (eval itself resumes from results.jsonl)
demo: install
	rm -rf runs/demo
	$(BIN)/locobench eval --preset quick --robot quadruped biped go2 --controller all --workers 2 --out runs/demo

lint: install
	$(BIN)/ruff check .

bench: install
	$(BIN)/locobench bench --out runs/bench.md

# The newest versions pyproject.toml allows, in a fresh .venv-latest: passes, or shows what a release
# broke before a fresh install meets it. Its freeze is what `make lock` copies into constraints.txt.
test-latest: gl
	rm -rf .venv-latest
	$(PYTHON) -m venv .venv-latest
	.venv-latest/bin/python -m pip install --upgrade pip
	.venv-latest/bin/python -m pip install $(TORCH)
	echo "$(TORCH)" > .venv-latest/torch.txt  # torch stays the CPU build: a newer one would be a CUDA download
	.venv-latest/bin/python -m pip install -c .venv-latest/torch.txt --upgrade --upgrade-strategy eager -e ".[dev,onnx]"
	.venv-latest/bin/python -m pip freeze --all --exclude-editable | sed 's/^torch==\([0-9.]*\)+.*/torch==\1/' \
	  | grep -v -e '^setuptools==' -e '^wheel==' > .venv-latest/freeze.txt
	.venv-latest/bin/python -m pytest -q
	@if grep -v '^#' constraints.txt | diff -q - .venv-latest/freeze.txt >/dev/null; then \
	  echo "constraints.txt is up to date"; \
	  else echo "passed with versions other than constraints.txt's:"; \
	  grep -v '^#' constraints.txt | diff - .venv-latest/freeze.txt | grep '^>' || true; \
	  echo "(make lock writes them into constraints.txt)"; fi

# constraints.txt := the versions `make test-latest` just passed with (left alone when they are the same)
lock: test-latest
	@if grep -v '^#' constraints.txt | diff -q - .venv-latest/freeze.txt >/dev/null; then echo "constraints.txt unchanged"; \
	  else { echo "# The exact versions the test suite passed with (make lock, on $$(date -u +%F)); make installs these."; \
	  cat .venv-latest/freeze.txt; } > constraints.txt; echo "constraints.txt updated"; fi

# The lower bounds of pyproject.toml, all at once (constraints-lowest.txt), in a fresh .venv-lowest.
test-lowest: gl
	rm -rf .venv-lowest
	$(PYTHON) -m venv .venv-lowest
	.venv-lowest/bin/python -m pip install $(TORCH)
	.venv-lowest/bin/python -m pip install -c constraints-lowest.txt -e ".[dev,onnx]"
	.venv-lowest/bin/python -m pytest -q

clean:
	rm -rf $(VENV) .venv-latest .venv-lowest runs .pytest_cache
