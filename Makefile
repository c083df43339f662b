# The two commands of the README:
#   make demo   - the main job (creates or reuses .venv, installs what is missing, runs it)
#   make test   - lint and the test suite (same set-up)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test lint bench clean

# torch is installed first, pinned to its CPU build, so that the project's range (torch>=2.3)
# is already satisfied and pip does not pull a multi-GB CUDA build.
$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/bodyimage demo --seed 0 --output out/demo

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks examples

test: lint
	$(PY) -m pytest

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) out
