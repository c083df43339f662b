# The commands of the README:
#   make demo   - the main job (creates or reuses .venv, installs what is missing, runs it)
#   make test   - lint and the test suite (same set-up)
#   make docs   - the documentation site into site/ (same set-up; strict: a broken link or
#                 reference fails). The set-up installs the docs extra: the test suite builds it,
#                 and the rerun extra: the tests read and serve a recording.
# and for CI (.ci/run runs it after `make test`):
#   make test-install - build the sdist and wheel, install the wheel in a fresh virtual
#                       environment outside the tree, make it read-only, run five commands from
#                       it (tests/test_wheel_install.py; minutes, so not part of `make test`)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test test-install lint docs bench clean

# torch is installed first, so that the project's range (torch>=2.3,<3) is already satisfied
# when the project is installed. The pin alone does not choose the build: which wheel of
# torch==2.13.0 pip takes is decided by the indexes pip is configured with (pip config list).
# This machine's pip configuration adds a local wheel folder holding the CPU build
# (torch-2.13.0+cpu), which pip prefers (a local version label sorts above the bare version);
# with only PyPI's index, the same pin on Linux installs the CUDA build (several GB). Elsewhere,
# point this line at PyTorch's own CPU wheel index (--index-url) for the CPU build.
# myo-sim (MyoSuite's models, the extra `myosuite`: examples/robots/myoarm) goes in without its
# dependencies: it asks for mujoco<4, but its models are data that MuJoCo 4 loads, and the suite's
# MyoArm test (tests/test_myoarm.py) runs on the MuJoCo the project's results are measured with.
$(STAMP): pyproject.toml Makefile
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[test,docs,rerun]'
	$(PY) -m pip install --quiet --no-deps myo-sim==0.2.4
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/bodyimage demo --seed 0 --output out/demo

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks studies examples docs/hooks

test: lint
	$(PY) -m pytest

# NO_MKDOCS_2_WARNING quiets a banner Material prints on every build about its own future.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

# -rP prints the wheel's size, the read-only method and each step's time.
test-install: $(STAMP)
	$(PY) -m pytest tests/test_wheel_install.py --slow-install -rP

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) out site
