# make run   - set up .venv (if needed) and open the ground-station TUI flying a simulated vehicle,
#              recording to flights/<UTC time>.mcap
# make test  - set up .venv (if needed), run the lint gates (make lint), then the whole test suite
# make test-fast - the same set-up, then only the pure, in-memory tests (no processes, no sockets, not slow;
#              markers set by tests/conftest.py): < 1 min
# make lint  - ruff check . and mypy (strict on link/ and controllers/, the rest within mypy-baseline.txt)
# make bench - set up .venv with the bench extra and run the benchmarks
# Re-running is quick: each step is a stamp file that is only rebuilt when its inputs change.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip --disable-pip-version-check -q
SRC    := $(shell find controllers sim_vehicle -name '*.py' 2>/dev/null)

.PHONY: run lint test test-fast bench compile clean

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
test: lint $(VENV)/.compiled
	@$(PY) -m pytest $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

test-fast: $(VENV)/.compiled
	@$(PY) -m pytest -q -m "not process and not slow" $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test-fast: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

bench: $(VENV)/.installed-bench $(VENV)/.compiled
	$(PY) bench/sim_speed.py
	$(PY) bench/vehicle_loop.py
	$(PY) bench/command_rtt.py
	$(PY) bench/campaign_speed.py

clean:
	rm -rf $(VENV) build *.egg-info
	find . -name __pycache__ -prune -exec rm -rf {} +
