# Two commands that work on a fresh machine: `make run` and `make test`.
# Each builds a git-ignored virtual environment from the pinned requirements
# when they changed, and is quick when it is up to date.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
SOLVER_VENV := .venv-solver
PIP_FLAGS := --disable-pip-version-check --quiet
SCENE ?= config/scenes/default.yaml
OUT ?= runs/default
STEPS ?= 42
# The slime as a surface on ~/surface, and the depth camera (config/cameras/front.yaml): at these rates
# both together take under 15% of the node's time on the default (bench/bench_surface.py).
SURFACE_RATE ?= 5.0
CAMERA ?= config/cameras/front.yaml
# The main job runs on its own ROS 2 domain, localhost only, so it never talks to other machines.
RUN_ENV := ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-73} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

.PHONY: run run-offline animation test test-all test-solver-only bench clean

$(VENV)/.stamp: requirements/*.txt setup.py setup.cfg
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install $(PIP_FLAGS) -r requirements/all.txt -c requirements/constraints.txt
	$(VENV)/bin/pip install $(PIP_FLAGS) --no-deps --no-build-isolation -e .
	touch $@

# The set-up also compiles every kernel into numba's cache (scripts/compile_kernels.py, about a minute on a
# fresh clone), so that no run, node or keyframe waits for the compiler; again, from a cleared cache, after
# any change to solver/ (numba checks a cached kernel against its own file only, not the files it calls).
SOLVER_SOURCES := $(shell find solver -name '*.py')
.kernels-cleared: $(SOLVER_SOURCES)
	$(PYTHON) scripts/clear_kernels.py
	touch $@

$(VENV)/.kernels: $(VENV)/.stamp .kernels-cleared
	$(VENV)/bin/python scripts/compile_kernels.py
	touch $@

$(SOLVER_VENV)/.stamp: requirements/solver.txt requirements/test-solver.txt
	test -x $(SOLVER_VENV)/bin/python || $(PYTHON) -m venv $(SOLVER_VENV)
	$(SOLVER_VENV)/bin/pip install $(PIP_FLAGS) -r requirements/test-solver.txt -c requirements/constraints.txt
	touch $@

# sim_node headless: the scene's keyframe schedule, STEPS steps as fast as possible, then a summary.
run: $(VENV)/.kernels
	$(RUN_ENV) $(VENV)/bin/sim_node --ros-args -p scene:=$(SCENE) -p max_steps:=$(STEPS) \
	  -p real_time_factor:=0.0 -p summary_path:=$(OUT)/summary.json -p record_mcap:=$(OUT)/run.mcap \
	  -p record_rrd:=$(OUT)/run.rrd -p surface_rate:=$(SURFACE_RATE) -p camera_file:=$(CAMERA)

# The same scene without ROS: slime-sim writes a trajectory and a summary.
run-offline: $(VENV)/.kernels
	$(VENV)/bin/slime-sim $(SCENE) --out $(OUT)-offline

# The README's animation (docs/slime.gif) from make run's log, its surface at 30 per simulated second (one
# frame each), and a screenshot of its rerun file in the web viewer (docs/rerun.png; needs Debian's chromium).
animation:
	$(MAKE) run SURFACE_RATE=30.0
	$(VENV)/bin/python scripts/animate.py $(OUT)/run.mcap docs/slime.gif
	$(VENV)/bin/python scripts/screenshot_rrd.py $(OUT)/run.rrd docs/rerun.png

# The whole suite, then the solver's tests again where no ROS wheel is installed.
test: test-all test-solver-only

test-all: $(VENV)/.kernels
	$(VENV)/bin/python -m pytest

test-solver-only: $(SOLVER_VENV)/.stamp .kernels-cleared
	$(SOLVER_VENV)/bin/python -c "import importlib.util as u, sys; sys.exit('rclpy is installed in $(SOLVER_VENV)' if u.find_spec('rclpy') else 0)"
	$(SOLVER_VENV)/bin/python -m pytest test/solver

bench: $(VENV)/.kernels
	$(VENV)/bin/python bench/bench_realtime.py
	$(VENV)/bin/python bench/bench_threads.py
	$(VENV)/bin/python bench/bench_step.py
	$(VENV)/bin/python bench/profile_step.py --integrator explicit
	$(VENV)/bin/python bench/profile_step.py --integrator sweeps --csv bench/results/profile_sweeps.csv
	$(VENV)/bin/python bench/bench_recording.py
	$(VENV)/bin/python bench/bench_keyframe_load.py
	$(VENV)/bin/python bench/soak_keyframes.py
	$(VENV)/bin/python bench/convergence.py
	$(VENV)/bin/python bench/bench_batch.py
	$(VENV)/bin/python bench/bench_colliders.py
	$(VENV)/bin/python bench/bench_surface.py
	$(VENV)/bin/python bench/study.py
	$(VENV)/bin/python bench/material_study.py
	$(VENV)/bin/python bench/bench_footprint.py --cold

clean:
	rm -rf $(VENV) $(SOLVER_VENV) runs build *.egg-info
