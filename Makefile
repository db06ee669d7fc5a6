# hushtune: the two commands are `make demo` and `make test`; both set themselves up.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup test demo bench lint typecheck clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	@# the simulator's numba compile (about a minute, once; says so when it runs), not in the first study
	$(PY) -m sim.compile
	@touch $(STAMP)

setup: $(STAMP)

lint: setup
	$(VENV)/bin/ruff check .

typecheck: setup
	$(VENV)/bin/mypy

test: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy
	$(VENV)/bin/pytest

demo: setup
	$(PY) -m services.cli demo

bench: setup
	@mkdir -p benchmarks/results
	@set -e; for f in benchmarks/*.py; do \
	  case "$$(basename $$f)" in _*) continue;; esac; \
	  echo "== $$f"; $(PY) $$f; done

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache benchmarks/results
