# shadelab: two commands do all the setup and the work.
#   make run    set up (system OSMesa, .venv, the project) and run the main job
#   make test   the same setup, then the test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.shadelab-installed

.PHONY: run test test-slow ci-table bench setup system clean

setup: $(STAMP)

# The system library pyrender renders with (headless Mesa). Installed only when missing; needs root.
system:
	@scripts/ensure-system-packages

$(STAMP): pyproject.toml constraints.txt | system
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test]'
	@touch $(STAMP)

run: setup
	$(BIN)/shadelab run configs/quickstart.yaml --out runs/quickstart

test: setup
	$(BIN)/python -m pytest

# Slow validations (Mitsuba matrix, full knob ranges); .ci/run runs these before its metric table.
test-slow: setup
	$(BIN)/python -m pytest -m slow

bench: setup
	$(BIN)/shadelab bench raster

clean:
	rm -rf $(VENV) .shadelab-cache runs *.egg-info
