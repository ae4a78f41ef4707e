# Vascular Parkour — every setup step lives here, so a fresh clone needs only `make test` or `make serve`.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The CPU build of torch lies on this machine's disk; never let pip reach for a CUDA build.
PIP_LOCAL := $(if $(wildcard /opt/wheels),--find-links /opt/wheels,)

.PHONY: test test-fast fmt cov lint check-env clean serve firmware-test frontend

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(PIP_LOCAL) "torch==2.13.0"
	$(PY) -m pip install --quiet $(PIP_LOCAL) -e ".[test,train,batch]"
	@# The benchmarks (and the tests' helpers) stay out of the wheel; the dev venv sees the checkout.
	$(PY) -c 'import site, pathlib; pathlib.Path(site.getsitepackages()[0], "vascular_parkour_checkout.pth").write_text("$(CURDIR)\n")'
	@# Compile AGP's construction and its short mode's passes (~35 s once), the exact
	@# planner's graph tests (~4 s), the separation test and the veto's forecast (~5 s each)
	@# into Numba's on-disk cache now, not at a first plan.
	$(PY) -c 'from planners.agp.construct import compiled_kernel; compiled_kernel()'
	$(PY) -c 'from planners.agp.agp2d import compiled_shorten; compiled_shorten()'
	$(PY) -c 'from planners.exact.optimal import load_kernel; load_kernel()'
	$(PY) -c 'from planners.separation import load_kernel; load_kernel()'
	$(PY) -c 'from planners.navigation.veto import load_kernel; load_kernel()'
	@touch $(STAMP)

check-env: $(STAMP)

# The npm assets (uPlot for the dashboard, Swagger UI for /docs), pinned by package-lock.json,
# copied to vendor/; the lockfile's eslint and typescript serve frontend/lint.sh (`make lint`).
FRONTEND_STAMP := frontend/vendor/.built
$(FRONTEND_STAMP): frontend/package.json frontend/package-lock.json frontend/build.sh
	frontend/build.sh
	@touch $@
frontend: $(FRONTEND_STAMP)

# Browser tests drive Debian's chromium (never a browser downloaded by a test tool).
CHROMIUM := /usr/bin/chromium
SUDO := $(if $(filter 0,$(shell id -u)),,sudo)
$(CHROMIUM):
	$(SUDO) apt-get update
	$(SUDO) apt-get install -y --no-install-recommends chromium

lint: $(STAMP) $(FRONTEND_STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy planners models hardware backend benchmarks tests
	$(VENV)/bin/lint-imports
	frontend/lint.sh

serve: $(STAMP) frontend
	$(VENV)/bin/parkour serve --rig sim

firmware-test:
	$(MAKE) -C hardware/firmware test

test: $(STAMP) lint frontend $(CHROMIUM)
	$(PY) -m pytest -q

# The inner loop: no lint, no browser, no slow tests.  Narrow it further with
# `make test-fast PYTEST_ARGS=tests/planners` (any pytest arguments).
PYTEST_ARGS ?=
test-fast: $(STAMP) frontend
	$(PY) -m pytest -q -m "not browser and not slow" $(PYTEST_ARGS)

# Rewrite the tree the way `make lint` wants it: safe ruff fixes (imports, pyupgrade), then format.
fmt: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

# The whole suite (as `make test`, without lint) under pytest-cov: a line and branch summary of
# the five packages on the terminal, the browsable report in out/coverage/index.html.
COV_PACKAGES := planners models hardware backend benchmarks
cov: $(STAMP) frontend $(CHROMIUM)
	@mkdir -p out
	COVERAGE_FILE=out/.coverage $(PY) -m pytest -q $(addprefix --cov=,$(COV_PACKAGES)) \
		--cov-branch --cov-report=term:skip-covered --cov-report=html:out/coverage $(PYTEST_ARGS)

clean:
	$(MAKE) -C hardware/firmware clean
	rm -rf frontend/node_modules frontend/vendor
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
