# make run   - set up .venv (if needed) and open the ground-station TUI flying a simulated vehicle,
#              recording to flights/<UTC time>.mcap
# make test  - set up .venv (if needed) and run the whole test suite
# make test-fast - the same set-up, then only the pure, in-memory tests (no processes, no sockets): < 1 min
# make bench - set up .venv with the bench extra and run the benchmarks
# Re-running is quick: each step is a stamp file that is only rebuilt when its inputs change.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip --disable-pip-version-check -q
SRC    := $(shell find controllers sim_vehicle -name '*.py' 2>/dev/null)

.PHONY: run test test-fast bench compile clean

# Pure tests: math, sans-IO protocol cores, models, rules, the recorder's in-memory parts.
FAST_TESTS := tests/controllers/test_smc.py tests/controllers/test_metrics.py \
	tests/link/test_codec.py tests/link/test_command.py tests/link/test_frames.py tests/link/test_ftp.py \
	tests/link/test_heartbeat.py tests/link/test_mission.py tests/link/test_params.py \
	tests/gcs/test_tui_models.py tests/gcs/test_settle_rule.py tests/gcs/test_pacing.py \
	tests/fuzz/test_nonfinite.py tests/fuzz/test_peer_cap.py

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

# pytest exit code 5 means "no tests collected": nothing was checked, so it fails like any other.
test: $(VENV)/.compiled
	@$(PY) -m pytest $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

test-fast: $(VENV)/.compiled
	@$(PY) -m pytest -q $(FAST_TESTS) $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test-fast: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

bench: $(VENV)/.installed-bench $(VENV)/.compiled
	$(PY) bench/sim_speed.py
	$(PY) bench/vehicle_loop.py
	$(PY) bench/command_rtt.py

clean:
	rm -rf $(VENV) build *.egg-info
	find . -name __pycache__ -prune -exec rm -rf {} +
