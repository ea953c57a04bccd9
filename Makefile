# The two commands of a fresh machine: `make run` and `make test` (see README).
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
SCENARIO ?= scenarios/standard_course.toml

.PHONY: setup run test test-all bench

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

setup: $(VENV)/.installed

run: setup
	$(PY) -m cosim run $(SCENARIO)

test: setup
	$(PY) -m pytest -q

test-all: setup
	$(PY) -m pytest -q -m ''

# bench_envelope.py (the issue 10 targets: hours of CPU) is left out: run it by hand.
bench: setup
	for b in $(filter-out benchmarks/bench_envelope.py,$(wildcard benchmarks/*.py)); do $(PY) $$b || exit 1; done
