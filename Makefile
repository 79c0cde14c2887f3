# sfuq: make report | make test | make test-min | make docs | make bench | make lint
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# test-min: a separate environment with exactly the declared minimum versions (pyproject floors)
VENV_MIN  := .venv-min
PY_MIN    := $(VENV_MIN)/bin/python
STAMP_MIN := $(VENV_MIN)/.installed

.PHONY: all venv report reproduce test test-min docs bench lint clean

all: test

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[dev,docs]'
	touch $(STAMP)

venv: $(STAMP)

report: $(STAMP)
	$(VENV)/bin/sfuq reproduce --out reports/paper
	$(VENV)/bin/sfuq run studies/default.toml --overwrite
	$(VENV)/bin/sfuq report reports/default
	$(VENV)/bin/sfuq run studies/planets.toml --overwrite
	$(VENV)/bin/sfuq report reports/planets
	$(VENV)/bin/sfuq run studies/correlated.toml --overwrite
	$(VENV)/bin/sfuq report reports/correlated
	$(VENV)/bin/sfuq run studies/model-form.toml --overwrite
	$(VENV)/bin/sfuq report reports/model-form
	@echo "reports/default/report.html, reports/planets/report.html, reports/correlated/report.html, reports/model-form/report.html and reports/paper/README.md are ready"

reproduce: $(STAMP)
	$(VENV)/bin/sfuq reproduce --out reports/paper

# two test processes (pytest-xdist), each taking whole files: a module's study runs are computed
# once, the examples of a docs page (one namespace) stay together. The files run longest first
# (tests/conftest.py: LONGEST_FIRST; --no-loadscope-reorder keeps that order instead of xdist's
# most-tests-first), so that no long file starts last; `make test TEST_ARGS=--cpu-per-file`
# prints the CPU seconds per file that order is taken from. TEST_JOBS=0: serially
TEST_JOBS ?= 2
TEST_ARGS ?=

test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile --no-loadscope-reorder $(TEST_ARGS)

$(STAMP_MIN): pyproject.toml tools/min_requirements.py
	rm -rf $(VENV_MIN)
	$(PYTHON) -m venv $(VENV_MIN)
	$(PY_MIN) -m pip install --upgrade pip
	$(PYTHON) tools/min_requirements.py pyproject.toml > $(VENV_MIN)/requirements-min.txt
	$(PY_MIN) -m pip install -r $(VENV_MIN)/requirements-min.txt
	$(PY_MIN) -m pip install --no-deps -e .
	$(PY_MIN) -m pip check
	touch $(STAMP_MIN)

test-min: $(STAMP_MIN)
	$(PY_MIN) -m pytest -q -p no:cacheprovider

# the site, into site/, every warning an error (mkdocs.yml: strict)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 DISABLE_MKDOCS_2_WARNING=true $(VENV)/bin/mkdocs build --strict

bench: $(STAMP)
	$(PY) benchmarks/run.py

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks

clean:
	rm -rf $(VENV) $(VENV_MIN) build site src/*.egg-info .pytest_cache
