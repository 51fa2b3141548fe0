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

# Two workers, each test file whole on one of them (its module fixtures computed once; each
# worker's node tests on a ROS domain of its own, test/rosproc.py).
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile test

test-long: $(STAMP)
	$(BIN)/python -m pytest -q -s -m long test

validate: $(STAMP)
	$(BIN)/lar-sim validate --out validation

bench: $(STAMP)
	$(BIN)/lar-sim bench triple_sphere --duration 20

clean:
	rm -rf $(VENV) build install log
