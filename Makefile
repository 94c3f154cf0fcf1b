# needle-steering: `make demo` runs the main job, `make test` runs every test.
# The venv is made here from requirements.txt (the single pinned list); nothing is
# expected to be installed by hand.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PKGS   := needle_plant needle_tracker needle_planner needle_controller needle_bringup
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench venv clean

venv: $(STAMP)

$(STAMP): requirements.txt $(foreach p,$(PKGS),src/$(p)/setup.py)
	$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "needle-steering needs Python >= 3.11, found " + sys.version.split()[0])'
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-build-isolation --no-deps $(foreach p,$(PKGS),-e src/$(p))
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/needle study fallahi-table2 --trials 3

test: $(STAMP)
	$(PY) -m pytest

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests bench
	$(VENV)/bin/ruff format --check src tests bench

bench: $(STAMP)
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV)
