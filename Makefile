# make run   - set up .venv (if needed) and open the ground-station TUI flying a simulated vehicle,
#              recording to flights/<UTC time>.mcap
# make test  - set up .venv (if needed), run the lint gates (make lint), then the whole test suite on two
#              pytest-xdist workers (--dist loadfile: a module's tests, and its module-scoped vehicle, on one worker)
# make test-fast - the same set-up, then only the pure, in-memory tests (no processes, no sockets, not slow;
#              bytecode caches written even where PYTHONDONTWRITEBYTECODE is set, so a re-run skips recompiling;
#              markers set by tests/conftest.py), on two pytest-xdist workers: < 1 min
# make lint  - ruff check . and mypy (strict on link/ and controllers/, the rest within mypy-baseline.txt)
# make test-px4 - the real-PX4 SITL flights (tests/px4), when PX4_BUILD points at a build; says SKIPPED otherwise
# make test-jmavsim - our autopilot flies jMAVSim (tests/jmavsim), when JMAVSIM_JAR names its built jar; else SKIPPED
# make bench - set up .venv with the bench extra and run the benchmarks
# Re-running is quick: each step is a stamp file that is only rebuilt when its inputs change.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip --disable-pip-version-check -q
SRC    := $(shell find controllers sim_vehicle -name '*.py' 2>/dev/null)

.PHONY: run lint test test-fast test-px4 test-jmavsim bench compile clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

$(VENV)/.installed: pyproject.toml | $(PY)
	$(PIP) install -e '.[test]'
	touch $@

$(VENV)/.installed-bench: pyproject.toml $(VENV)/.installed
	$(PIP) install -e '.[test,bench]'
	touch $@

# Compile the numba kernels once at install time (cached on disk beside the sources), so that the
# first flight does not pay for it.
$(VENV)/.compiled: $(VENV)/.installed $(SRC)
	$(PY) -m sim_vehicle.precompile
	touch $@

compile: $(VENV)/.compiled

run: $(VENV)/.compiled
	@mkdir -p flights
	$(VENV)/bin/gcs tui --sim --record flights/$$(date -u +%Y%m%dT%H%M%SZ).mcap

# The gates: any ruff finding or a mypy error beyond the baseline fails (and stops make test before pytest).
lint: $(VENV)/.installed
	$(PY) -m ruff check .
	$(PY) .ci/mypy_gate.py

# pytest exit code 5 means "no tests collected": nothing was checked, so it fails like any other.
# The client fuzz test runs alone after the rest: with a second worker beside it, the forged frames still in the
# kernel's buffer when the fuzz ends reach its "after the fuzz" checks (README, known limitations).
FUZZ_ALONE := tests/fuzz/test_fuzz_client.py::test_the_client_holds_up_under_fuzz
test: lint $(VENV)/.compiled
	@$(PY) -m pytest -n 2 --dist loadfile --deselect $(FUZZ_ALONE) $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5): failing" >&2; fi; \
	if [ $$rc -ne 0 ]; then exit $$rc; fi; \
	$(PY) -m pytest -q $(FUZZ_ALONE); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

test-fast: $(VENV)/.compiled
	@PYTHONDONTWRITEBYTECODE= $(PY) -m pytest -q -n 2 -m "not process and not slow" $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test-fast: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

# Real PX4 SITL flights (tests/px4): PX4_BUILD=<PX4>/build/px4_sitl_default (docs/px4-sitl.md); PX4 binds fixed
# ports on 0.0.0.0, so they run in a private network namespace (unshare -rn: no root needed where user
# namespaces are allowed). Without PX4_BUILD this says so and exits 0: nothing of CI needs PX4.
test-px4: $(VENV)/.compiled
	@if [ -z "$$PX4_BUILD" ]; then \
	  echo "make test-px4: PX4_BUILD is not set: the PX4 flights are SKIPPED (build PX4 per docs/px4-sitl.md)"; \
	  exit 0; fi; \
	unshare -rn sh -c 'ip link set lo up && PX4_NETNS=1 $(PY) -m pytest -q -p no:cacheprovider tests/px4 $(PYTEST_ARGS)'; \
	rc=$$?; if [ $$rc -eq 5 ]; then echo "make test-px4: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

# Our autopilot against jMAVSim (tests/jmavsim): JMAVSIM_JAR=<build>/out/production/jmavsim_run.jar (README,
# "Against jMAVSim"); jMAVSim's TCP port listens on every interface, so this runs in a private network namespace.
test-jmavsim: $(VENV)/.compiled
	@if [ -z "$$JMAVSIM_JAR" ]; then \
	  echo "make test-jmavsim: JMAVSIM_JAR is not set: the jMAVSim flights are SKIPPED (README: Against jMAVSim)"; \
	  exit 0; fi; \
	unshare -rn sh -c 'ip link set lo up && JMAVSIM_NETNS=1 $(PY) -m pytest -q -p no:cacheprovider tests/jmavsim $(PYTEST_ARGS)'; \
	rc=$$?; if [ $$rc -eq 5 ]; then echo "make test-jmavsim: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

bench: $(VENV)/.installed-bench $(VENV)/.compiled
	$(PY) bench/sim_speed.py
	$(PY) bench/vehicle_loop.py
	$(PY) bench/command_rtt.py
	$(PY) bench/campaign_speed.py

clean:
	rm -rf $(VENV) build *.egg-info
	find . -name __pycache__ -prune -exec rm -rf {} +
