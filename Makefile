# Entry points: `make run` (the main job), `make test` (the fast tier), `make test-all` (both tiers).
# Both bootstrap .venv on a fresh machine; the CPU torch build goes in first so
# that the `torch>=2.2` range in pyproject.toml is already satisfied. requirements.lock pins every
# package to the versions that made the committed reports (LOCK= installs from the ranges alone).
VENV ?= .venv
PY := $(VENV)/bin/python
TORCH_CPU ?= torch==2.13.0
LOCK ?= requirements.lock
CONSTRAINTS := $(if $(LOCK),-c $(LOCK))

.PHONY: venv run lint test test-all bench lock clean

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml $(LOCK)
	python3 -m venv $(VENV)
	$(PY) -m pip install -q $(TORCH_CPU) || echo "CPU torch build not available here; pip resolves torch from pyproject.toml"
	$(PY) -m pip install -q $(CONSTRAINTS) -e '.[dev]'
	touch $@

# Rewrite requirements.lock from what .venv holds (after a deliberate upgrade: rerun `make run`).
lock: venv
	{ sed -n '1,2p' requirements.lock; $(PY) -m pip freeze --exclude-editable | grep -v '^-e'; } > requirements.lock.new
	mv requirements.lock.new requirements.lock

run: venv
	$(VENV)/bin/mvvbench

# The formatter and the linter ([tool.ruff] in pyproject.toml); `ruff format .` fixes the first.
lint: venv
	$(VENV)/bin/ruff format --check --quiet .
	$(VENV)/bin/ruff check --quiet .

# The fast tier: everything but the end-to-end tests (marked slow).
test: venv lint
	$(PY) -m pytest -q -p no:cacheprovider -m "not slow"

# Both tiers: what .ci/run runs.
test-all: venv lint
	$(PY) -m pytest -q -p no:cacheprovider

bench: venv
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) .mvvbench_cache outputs multirun mlflow.db
