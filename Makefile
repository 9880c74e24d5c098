# Two commands on a fresh clone:
#   make sim SCENARIO=s_shape     install into .venv (first run), train, reproduce, execute on Baxter
#   make test                     install into .venv (first run), run the test suite
SCENARIO ?= s_shape
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
ARGS ?=

.PHONY: install test sim reproduce table bench bench-table clean help

help:
	@echo "make sim SCENARIO=s_shape   train, reproduce with every method, execute on the simulated Baxter"
	@echo "make reproduce SCENARIO=v_shape   train and reproduce only (no robot)"
	@echo "make table                  every scenario x method over 10 seeds -> results/REPORT.md (+ CSV, figures)"
	@echo "make test                   run the tests"
	@echo "make bench                  speed figures (medians, ratios against baselines)"
	@echo "make bench-table            wall time of make table, and the speed-up of its workers"
	@echo "Pass extra CLI flags with ARGS='--method hmmr --seed 3'"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[dev,lasa,cluster]'
	$(PY) -c 'from hmmr_bullet.core.kernel import main; main()'
	touch $(STAMP)

install: $(STAMP)

# pytest-xdist processes (auto: one per core); TEST_WORKERS=0 runs the tests in one process
TEST_WORKERS ?= auto

test: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup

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
