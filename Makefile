# locoadapt developer commands. Each target creates .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test bench lint clean weights reproduce

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,video]'
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/locoadapt demo

test: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# Relearn the shipped weights with the paper's protocol (about 20 min on 2 cores).
weights: $(STAMP)
	$(VENV)/bin/locoadapt learn walk --out runs/weights/walk
	$(VENV)/bin/locoadapt learn steer --base runs/weights/walk --out runs/weights/steer
	$(VENV)/bin/locoadapt learn climb --base runs/weights/walk --out runs/weights/climb
	$(PY) -m locoadapt.experiments.ship runs/weights

reproduce: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/locoadapt reproduce --out runs/reproduce

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache .ruff_cache
