# railhunt: the entry points. Every target creates the virtual environment first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# Python's byte-code cache on, whatever the shell says: numba's cache is in the same
# __pycache__ folders anyway, and without it every process compiles the generated modules'
# source again and pytest rewrites every test file again (2.2 s a worker); warm make test
# 198 -> 190 s, 383 -> 366 CPU-s
unexport PYTHONDONTWRITEBYTECODE

.PHONY: install generate test run bench figures lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-compile -e '.[test]'
	@# byte-compiled on every core (pip compiles one file after another): make install in
	@# a fresh clone 37-40 s -> 31-32 s; -q prints only the files that fail
	$(PY) -m compileall -q -j 0 $(VENV)/lib || echo "note: the files above were not byte-compiled (they compile when imported)"
	touch $(STAMP)

install: $(STAMP)

generate: $(STAMP)
	PYTHONHASHSEED=0 $(PY) -m derivation generate
	PYTHONHASHSEED=0 $(PY) -m derivation audit

# on every core; the tests of one model share a worker, so each model compiles once
# (tests/conftest.py); numba's cache on disk is shared by the workers
test: $(STAMP)
	$(PY) -m pytest -q -n auto --dist loadgroup --no-loadscope-reorder

run: $(STAMP)
	$(PY) -m railhunt.sweep

figures: $(STAMP)
	$(PY) -m railhunt.figures

bench: $(STAMP)
	$(PY) -m benchmarks

lint: $(STAMP)
	$(PY) -m compileall -q derivation railhunt tests

clean:
	rm -rf $(VENV) build *.egg-info
