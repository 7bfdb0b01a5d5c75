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

.PHONY: install test demo bench clean

install: $(STAMP)

$(STAMP): requirements.txt setup.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	$(PY) setup.py --quiet build_ext --inplace
	touch $(STAMP)

test: install
	mkdir -p out/ros_log
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-$$(( $$$$ % 90 + 5 ))} $(PY) -m pytest -q test

demo: install
	$(VENV)/bin/bridge-modal solve examples/three_span_two_vehicles.yaml --modes 16

bench: install
	$(PY) bench/solver_bench.py

clean:
	rm -rf build out *.egg-info bridge_modal/core/_wwkernel*.so
