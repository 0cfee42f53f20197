# Quick start:  make demo   (set up + run the main job on the sample white paint)   |   make test   (set up + run the tests)
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
TSTAMP  := $(VENV)/.installed-test

.PHONY: setup setup-test demo test bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e .
	touch $@

$(TSTAMP): $(STAMP)
	@# pySCATMECH (NIST SCATMECH) compiles from source; where it cannot be built the suite
	@# still runs against the frozen reference tables in tests/reference/.
	$(BIN)/pip install -q -e '.[test]' || { echo "WARNING: pySCATMECH could not be built; live oracle tests will skip"; $(BIN)/pip install -q -e '.[test-core]'; }
	touch $@

setup: $(STAMP)
setup-test: $(TSTAMP)

demo: $(STAMP)
	$(BIN)/pbrdf-fit run configs/white_paint.yaml

test: $(TSTAMP)
	$(BIN)/ruff check .
	@# one pytest worker per core (pytest-xdist), whole files per worker (module fixtures run once);
	@# the 25 slowest tests are listed at the end
	$(BIN)/python -m pytest -q -n auto --dist loadfile --durations=25

bench: $(TSTAMP)
	@# every benchmark, then reports/performance.md from their JSON (1.5-2 h on 2 cores)
	$(BIN)/python benchmarks/model_eval.py
	$(BIN)/python benchmarks/accuracy_vs_time.py
	$(BIN)/python benchmarks/dhr_vs_scatmech.py
	$(BIN)/python benchmarks/fit_baseline.py
	$(BIN)/python benchmarks/scaling.py
	$(BIN)/python benchmarks/loaders.py
	$(BIN)/python benchmarks/scene.py
	$(BIN)/python benchmarks/scene_accuracy.py
	$(BIN)/python benchmarks/sampler_bound.py
	$(BIN)/python benchmarks/main_job.py
	$(BIN)/python benchmarks/calibration.py
	$(BIN)/python benchmarks/decisions.py
	$(BIN)/python benchmarks/stability_sweep.py
	$(BIN)/python benchmarks/batch.py
	$(BIN)/python benchmarks/fit.py
	$(BIN)/python benchmarks/fit_moves.py
	$(BIN)/python benchmarks/plan.py
	$(BIN)/python benchmarks/performance_report.py

clean:
	rm -rf $(VENV) .pytest_cache
