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

bench: .venv
	@for script in bench/*.py; do \
		[ -e "$$script" ] || continue; \
		echo "== $$script"; \
		$(PYTHON) "$$script" || exit 1; \
	done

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
