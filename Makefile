# Two commands on a fresh clone:
#   make sim SCENARIO=s_shape     install into .venv (first run), train, reproduce, execute on Baxter
#   make test                     install into .venv (first run), run the test suite
#   make test-python PYTHON=python3.13   the suite on another installed interpreter (.venv-3.13)
SCENARIO ?= s_shape
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
ARGS ?=

# pybullet (3.2.7, the newest) has wheels for CPython 3.10 and 3.11 only: on 3.12 and later pip
# compiles it from its source. Unless PYTHON is given, the venv is made with the first of these
# that runs (a pyenv shim of a version not selected does not) and is one of those two, else python3.
WHEEL_PYTHONS := python3 python3.11 python3.10
has_wheels = $(1) -c 'import sys; sys.exit(not (3, 10) <= sys.version_info[:2] <= (3, 11))' >/dev/null 2>&1
PYTHON ?= $(firstword $(foreach p,$(WHEEL_PYTHONS),$(shell $(call has_wheels,$(p)) && echo $(p))) python3)

.PHONY: install test test-python sim reproduce table bench bench-table clean help

help:
	@echo "make sim SCENARIO=s_shape   train, reproduce with every method, execute on the simulated Baxter"
	@echo "make reproduce SCENARIO=v_shape   train and reproduce only (no robot)"
	@echo "make table                  every scenario x method over 10 seeds -> results/REPORT.md (+ CSV, figures)"
	@echo "make test                   run the tests"
	@echo "make test-python PYTHON=python3.13   run the tests on another interpreter, in its own .venv-3.13"
	@echo "make bench                  speed figures (medians, ratios against baselines)"
	@echo "make bench-table            wall time of make table, and the speed-up of its workers"
	@echo "Pass extra CLI flags with ARGS='--method hmmr --seed 3'"

# The first run makes the venv; before a long build it says what will be compiled and checks
# what that needs, so that a missing compiler is one line now, not an error after minutes. The
# venv ignores itself in git (a .venv-3.13 of make test-python is not in .gitignore).
$(STAMP): pyproject.toml
	@if [ ! -x $(PY) ]; then \
	  $(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] < (3, 10))' 2>/dev/null || \
	    { echo "make: $(PYTHON) is not a Python >= 3.10 that runs here; give one: make PYTHON=python3.11 ..."; exit 1; }; \
	  v=$$($(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])'); \
	  $(PYTHON) -c 'import ensurepip' 2>/dev/null || \
	    { echo "make: $(PYTHON) ($$v) cannot make a venv: install python$$v-venv (Debian/Ubuntu: apt install python$$v-venv)"; exit 1; }; \
	  if $(call has_wheels,$(PYTHON)); then \
	    echo "make: installing into $(VENV) with $(PYTHON) (Python $$v): every dependency from a wheel: 2-3 minutes with the compile of the rollout after it"; \
	  else \
	    echo "make: Python $$v ($(PYTHON)): pybullet has no wheel for it, so pip will compile it from source (an 80 MB download, then about 10 minutes of compiling on 2 cores, more on a busy machine; needs a C++ compiler, the Python $$v headers and python$$v-venv: apt install g++ python$$v-dev python$$v-venv). A Python 3.10 or 3.11 is ready in 2-3 minutes: make PYTHON=python3.11 ..."; \
	    command -v "$${CXX:-c++}" >/dev/null || \
	      { echo "make: no C++ compiler ($${CXX:-c++}) to build pybullet: apt install g++ (or use Python 3.10/3.11)"; exit 1; }; \
	    $(PYTHON) -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' || \
	      { echo "make: no Python $$v headers (Python.h) to build pybullet: apt install python$$v-dev (or use Python 3.10/3.11)"; exit 1; }; \
	  fi; \
	  $(PYTHON) -m venv $(VENV) || exit 1; \
	  echo '*' > $(VENV)/.gitignore; \
	fi
	@# pip shows its progress where a dependency is compiled; quiet otherwise
	@q=$$($(call has_wheels,$(PY)) && echo " --quiet"); set -x; $(PY) -m pip install$$q -e '.[dev,lasa,cluster]'
	@# the package's bytecode, as pip writes it for a regular install but not for an editable one:
	@# each command's process then reads it instead of compiling every module it imports
	$(PY) -m compileall -q hmmr_bullet
	$(PY) -c 'from hmmr_bullet.core.kernel import main; main()'
	$(PY) -c 'from hmmr_bullet.robot.law import warm; warm()'
	touch $(STAMP)

install: $(STAMP)

# pytest-xdist processes (auto: one per core); TEST_WORKERS=0 runs the tests in one process
TEST_WORKERS ?= auto

test: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup

# the suite on another interpreter, in a venv of its own beside .venv: PYTHON=python3.13 -> .venv-3.13
test-python:
	@case "$(origin PYTHON)" in "command line"|environment) ;; \
	  *) echo "make test-python needs an interpreter: make test-python PYTHON=python3.13"; exit 2;; esac
	@v=$$($(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])') || \
	  { echo "make: $(PYTHON) does not run here"; exit 2; }; \
	$(MAKE) --no-print-directory test PYTHON=$(PYTHON) VENV=.venv-$$v TEST_WORKERS=$(TEST_WORKERS)

reproduce: $(STAMP)
	$(VENV)/bin/hmmr-bullet reproduce $(SCENARIO) $(ARGS)

sim: $(STAMP)
	$(VENV)/bin/hmmr-bullet sim $(SCENARIO) $(ARGS)

table: $(STAMP)
	$(VENV)/bin/hmmr-bullet table $(ARGS)

bench: $(STAMP)
	$(PY) benchmarks/run.py

bench-table: $(STAMP)
	$(PY) benchmarks/bench_table.py

clean:
	rm -rf results .pytest_cache
