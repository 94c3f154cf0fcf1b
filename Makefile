# needle-steering: `make demo` runs the main job, `make test` runs every test.
# The venv is made here from requirements.txt (the single pinned list); nothing is
# expected to be installed by hand.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PKGS   := needle_plant needle_tracker needle_planner needle_controller needle_bringup
STAMP  := $(VENV)/.installed
# rclpy_zenoh is installed only where no real rclpy is importable (a sourced ROS 2 Jazzy
# puts its rclpy on PYTHONPATH, which the venv's python sees too).
HAVE_ROS_RCLPY := $(PY) -c "import rclpy, sys; sys.exit('rclpy_zenoh' in rclpy.__file__)"

.PHONY: demo test test-under-load lint bench venv clean sample-bag results

venv: $(STAMP)

# examples/my_controller: the example plug-in law (docs/plugins.md), installed so that CI runs
# its tests (controller_type pd_spin)
EXAMPLES := examples/my_controller

$(STAMP): requirements.txt $(foreach p,$(PKGS),src/$(p)/setup.py) src/rclpy_zenoh/pyproject.toml \
          $(foreach e,$(EXAMPLES),$(e)/pyproject.toml)
	$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "needle-steering needs Python >= 3.11, found " + sys.version.split()[0])'
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet "$$(grep '^pip==' requirements.txt)"
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-build-isolation --no-deps $(foreach p,$(PKGS),-e src/$(p))
	$(PY) -m pip install --quiet --no-build-isolation --no-deps $(foreach e,$(EXAMPLES),-e $(e))
	@if $(HAVE_ROS_RCLPY) 2>/dev/null; then \
	  echo "ROS 2 rclpy found: $$($(PY) -c 'import rclpy; print(rclpy.__file__)'); not installing rclpy_zenoh"; \
	else \
	  $(PY) -m pip install --quiet --no-build-isolation --no-deps \
	    --config-settings editable_mode=compat -e src/rclpy_zenoh; \
	fi
	touch $(STAMP)

# the default scenario (Fallahi case 1) as a node graph, recorded to bags/; prints the metrics
# table and where the bag and plots are
demo: $(STAMP)
	$(VENV)/bin/needle run

# the small committed sample bag (bags/README.md)
sample-bag: $(STAMP)
	rm -rf bags/sample_fallahi_case1
	$(VENV)/bin/needle run bags/sample_scenario.yaml --bag bags/sample_fallahi_case1 --no-plots --no-scene

# the suite on TEST_WORKERS pytest-xdist workers (a test file stays on one worker: module fixtures
# run once); most tests wait on processes, so two workers on two cores cut the wall time
TEST_WORKERS ?= 2
test: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile

# the suite 5 times in a row with 2 CPU hogs (reliability: a suite that never flakes); ~1 h
test-under-load: $(STAMP)
	$(PY) tests/stress/suite_under_load.py --runs 5 --hogs 2 -n $(TEST_WORKERS) --dist loadfile

# ruff, then mypy on the five needle packages (settings: [tool.mypy] in pyproject.toml)
lint: $(STAMP)
	$(VENV)/bin/ruff check src tests bench tools examples
	$(VENV)/bin/ruff format --check src tests bench tools examples
	cd src && ../$(VENV)/bin/mypy --config-file ../pyproject.toml --python-version 3.11 \
	  $(foreach p,$(PKGS),-p $(p))

bench: $(STAMP)
	$(PY) bench/run_all.py

# the README's results blocks (full: the acceptance settings; quick: re-checked by a test) and
# the parameter table of docs/realism.md, regenerated from the studies
results: $(STAMP)
	$(PY) -W ignore -m needle_bringup.results --readme README.md --realism-doc docs/realism.md

clean:
	rm -rf $(VENV)
