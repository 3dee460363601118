# granfrac: `make test` (fast tests), `make demo` (a small run and its report).

VENV := .venv
PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: .venv test test-slow test-all bench lint demo clean-cache

# The virtualenv, (re)installed whenever pyproject.toml changes.
.venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PYTHON) || python3 -m venv $(VENV)
	$(PYTHON) -m pip install -e '.[test]'
	touch $(STAMP)

# The tests run in TEST_WORKERS processes (pytest-xdist), each test on the first one free: most
# of a fresh clone's test time is Numba compiling, on one core per process.
TEST_WORKERS ?= 2
PYTEST := $(VENV)/bin/pytest -q -n $(TEST_WORKERS) --dist worksteal

test: .venv
	$(PYTEST) -m "not slow"

test-slow: .venv
	$(PYTEST) -m slow

test-all: .venv
	$(PYTEST)

# The quick benchmarks, which need nothing but the repository (under a minute once compiled):
# one step of settled piles, the demo's sample under load, the cost of a checkpoint. The others
# take a run folder (kernels, scale, solve, sweep, versus) or are studies of their own
# (accuracy, fidelity, stability, shapes, memory, compile, pack): the docs give their commands.
bench: .venv
	$(PYTHON) bench/step.py --steps 30 --settle 100 --sizes 1000 5000
	$(PYTHON) bench/load.py
	$(PYTHON) bench/checkpoint.py

lint: .venv
	$(PYTHON) -m compileall -q src tests
	@if $(PYTHON) -m pyflakes --version >/dev/null 2>&1; then $(PYTHON) -m pyflakes src tests; \
	else echo "pyflakes not installed: skipped"; fi

# Numba's compiled kernels (cache=True, in __pycache__ beside the sources). A kernel's cache
# entry follows its own file only: after editing a module whose kernels another one inlines or
# calls (contact/narrow.py into contact/detect.py), empty it, or the old code runs on.
clean-cache:
	find src bench tests -name __pycache__ -type d -prune -exec rm -rf {} +

demo: .venv
	$(VENV)/bin/granfrac run configs/demo.yaml
	@echo "report pictures: runs/demo/report/"
