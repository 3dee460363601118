# granfrac: `make test` (fast tests), `make demo` (a small run and its report).

VENV := .venv
PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: .venv test test-slow test-all bench lint demo

# The virtualenv, (re)installed whenever pyproject.toml changes.
.venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PYTHON) || python3 -m venv $(VENV)
	$(PYTHON) -m pip install -e '.[test]'
	touch $(STAMP)

test: .venv
	$(VENV)/bin/pytest -m "not slow" -q

test-slow: .venv
	$(VENV)/bin/pytest -m slow -q

test-all: .venv
	$(VENV)/bin/pytest -q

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

demo: .venv
	$(VENV)/bin/granfrac run configs/demo.yaml
	@echo "report pictures: runs/demo/report/"
