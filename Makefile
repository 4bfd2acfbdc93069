# Two entry points: `make run` (the main job) and `make test` (the test suite).
# Both bootstrap .venv on a fresh machine; the CPU torch build goes in first so
# that the `torch>=2.2` range in pyproject.toml is already satisfied.
VENV ?= .venv
PY := $(VENV)/bin/python
TORCH_CPU ?= torch==2.13.0

.PHONY: venv run test bench clean

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q $(TORCH_CPU) || echo "CPU torch build not available here; pip resolves torch from pyproject.toml"
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

run: venv
	$(VENV)/bin/mvvbench

test: venv
	$(PY) -m pytest -q -p no:cacheprovider

bench: venv
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) .mvvbench_cache outputs multirun mlflow.db
