# Two commands on a fresh clone:
#   make sim SCENARIO=s_shape     install into .venv (first run), train, reproduce, execute on Baxter
#   make test                     install into .venv (first run), run the test suite
SCENARIO ?= s_shape
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
ARGS ?=

.PHONY: install test sim reproduce bench clean help

help:
	@echo "make sim SCENARIO=s_shape   train, reproduce with every method, execute on the simulated Baxter"
	@echo "make reproduce SCENARIO=v_shape   train and reproduce only (no robot)"
	@echo "make test                   run the tests"
	@echo "make bench                  speed figures (medians, ratios against baselines)"
	@echo "Pass extra CLI flags with ARGS='--method hmmr --seed 3'"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[dev,lasa]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

reproduce: $(STAMP)
	$(VENV)/bin/hmmr-bullet reproduce $(SCENARIO) $(ARGS)

sim: $(STAMP)
	$(VENV)/bin/hmmr-bullet sim $(SCENARIO) $(ARGS)

bench: $(STAMP)
	$(PY) benchmarks/run.py

clean:
	rm -rf results .pytest_cache
