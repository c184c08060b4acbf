# locoadapt developer commands. Each target creates .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# The exact versions the test suite passed with (all extras), made by `make lock`.
LOCK := requirements/lock.txt
LOCK_EXTRAS := --extra test --extra video --extra hardware --extra gym
UV_VERSION := 0.13.15
# `make test-latest`: the newest releases, no lock, in a venv of its own.
LATEST := .venv-latest

.PHONY: demo test test-latest bench lint lock clean weights modules reproduce

# Installed by uv (the lock's own tool, pinned): exactly the lock's versions, in seconds
# once its cache is warm (pip took about a minute for the same set).
UV := $(VENV)/bin/uv

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet uv==$(UV_VERSION)
	$(UV) pip install --quiet --python $(PY) -r $(LOCK)
	$(UV) pip install --quiet --python $(PY) --no-deps -e .
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/locoadapt demo

# pytest-xdist workers: two per core. Many tests wait (on subprocesses, on the wall clock
# of the real-time bus tests, which tests/conftest.py keeps on one worker), and on a machine
# busy with other work more workers keep the suite's share of the cores. Measured on
# 2 cores, whole suite: 3 workers 244 s idle, 4 workers 189 s idle. TEST_WORKERS=0 runs
# the suite in this process.
TEST_WORKERS ?= $(shell $(PYTHON) -c "import os; print(2 * len(os.sched_getaffinity(0)))")
PYTEST_ARGS := -q -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder --durations=15

test: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m pytest $(PYTEST_ARGS)

# The same suite against the newest release of every dependency (finds a breaking upstream
# release before it reaches the lock). Upgrades .venv-latest eagerly on every call.
test-latest:
	test -x $(LATEST)/bin/python || $(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/python -m pip install --quiet --upgrade pip
	$(LATEST)/bin/python -m pip install --quiet --upgrade --upgrade-strategy eager \
	    -e '.[test,video,hardware,gym]'
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(LATEST)/bin/python -m pytest $(PYTEST_ARGS)

# Re-resolve the lock to the newest releases; then run `make test` and commit the lock.
lock: $(STAMP)
	$(UV) pip compile pyproject.toml $(LOCK_EXTRAS) --universal \
	    --fork-strategy fewest --python-version 3.11 --upgrade --quiet -o $(LOCK)
	@echo "$(LOCK) refreshed; run 'make test' before committing it"

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# Relearn the shipped weights with the paper's protocol (33 min on 2 idle cores at 1/960 s:
# walk 5.5, steer 10.9, climb 16.7 min, measured by `reproduce --learn`).
# `make weights ROBOT=quadruped`: another registered robot's (runs/weights-quadruped).
ROBOT ?= morf
WEIGHTS_RUNS := runs/weights$(if $(filter-out morf,$(ROBOT)),-$(ROBOT))

weights: $(STAMP)
	$(VENV)/bin/locoadapt learn walk --robot $(ROBOT) --out $(WEIGHTS_RUNS)/walk
	$(VENV)/bin/locoadapt learn steer --robot $(ROBOT) --base $(WEIGHTS_RUNS)/walk --out $(WEIGHTS_RUNS)/steer
	$(VENV)/bin/locoadapt learn climb --robot $(ROBOT) --base $(WEIGHTS_RUNS)/walk --out $(WEIGHTS_RUNS)/climb
	$(PY) -m locoadapt.experiments.ship $(WEIGHTS_RUNS) $(ROBOT)

# The authors' framework's modules (obstacle, tilt, low; docs/modules.md) on the shipped
# base, learned after `make weights`, into modules.json next to combined.json (whose paper
# modules they leave as they are). MORF only: the quadruped has no top_range sensor.
# Protocol of the shipped modules.json: 1 run x 8 rollouts, seed 0, iterations as below
# (1:02, 1:18 and 1:57 min, 4:38 in all with the ship step, on the idle 2-core machine).
MODULES_RUNS := runs/modules
modules: $(STAMP)
	$(VENV)/bin/locoadapt learn obstacle --runs 1 --iterations 29 --rollouts 8 --no-eval --out $(MODULES_RUNS)/obstacle
	$(VENV)/bin/locoadapt learn tilt --runs 1 --iterations 16 --rollouts 8 --no-eval --out $(MODULES_RUNS)/tilt
	$(VENV)/bin/locoadapt learn low --runs 1 --iterations 20 --rollouts 8 --no-eval --out $(MODULES_RUNS)/low
	$(PY) -m locoadapt.experiments.ship --modules $(MODULES_RUNS)

reproduce: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/locoadapt reproduce --out runs/reproduce

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks

clean:
	rm -rf $(VENV) $(LATEST) build *.egg-info src/*.egg-info .pytest_cache .ruff_cache
