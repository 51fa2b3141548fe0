# Set-up and entry points. `make run` / `make test` create the local virtual environment first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run test test-long bench validate clean

$(STAMP): setup.py requirements-ros.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements-ros.txt -e '.[test,report,view]' colcon-common-extensions moordyn
	$(BIN)/lar-sim warm
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/lar-sim bringup triple_sphere_gusts --out run.mcap
	$(BIN)/lar-sim report run.mcap --out run_report

# Serial. `pytest -n 2 --dist loadfile test` (pytest-xdist, in the test extra) takes about
# 16.5 min against 24 serially on 2 cores, but in 3 runs on two workers one timing-sensitive
# node test failed each time, a different one each time (docs/speed.md).
test: $(STAMP)
	$(BIN)/python -m pytest -q test

test-long: $(STAMP)
	$(BIN)/python -m pytest -q -s -m long test

validate: $(STAMP)
	$(BIN)/lar-sim validate --out validation

bench: $(STAMP)
	$(BIN)/lar-sim bench triple_sphere --duration 20

clean:
	rm -rf $(VENV) build install log
