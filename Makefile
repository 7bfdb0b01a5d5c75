# bridge_modal: `make test` and `make demo` are all a new user needs.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

# Tests talk to real DDS: keep them on this machine, on a domain of their own, with logs in
# the tree (HOME may be unset in CI).
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_LOG_DIR ?= $(CURDIR)/out/ros_log
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: install test demo bags schemas docs bench clean

install: $(STAMP)

$(STAMP): requirements.txt requirements-nodeps.txt requirements-colcon.txt setup.py bridge_modal/core/_wwkernel.c bridge_modal/twin/_vbikernel.c
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -r requirements-nodeps.txt
	rm -rf $(VENV)/colcon
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --target $(VENV)/colcon \
	    -r requirements-colcon.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	$(PY) setup.py --quiet build_ext --inplace
	touch $(STAMP)

test: install
	mkdir -p out/ros_log
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-$$(( $$$$ % 90 + 5 ))} $(PY) -m pytest -q test

# The real node on bag 3 over DDS: out/demo.mcap (what it saw and said) and out/demo.png.
demo: install
	mkdir -p out/ros_log
	$(PY) examples/demo.py

# Regenerate the bundled bags and the message schemas (both committed; tests check them).
bags: install
	$(PY) bags/make_bags.py

schemas: install
	$(PY) -m bridge_modal.io.schemas

# docs/validation.md and its figures, every published number beside ours (~15 s).
docs: install
	$(PY) docs/make_validation.py

bench: install
	$(PY) bench/solver_bench.py

clean:
	rm -rf build out *.egg-info bridge_modal/core/_wwkernel*.so bridge_modal/twin/_vbikernel*.so
