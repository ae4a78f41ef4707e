# Vascular Parkour — every setup step lives here, so a fresh clone needs only `make test` or `make serve`.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The CPU build of torch lies on this machine's disk; never let pip reach for a CUDA build.
PIP_LOCAL := $(if $(wildcard /opt/wheels),--find-links /opt/wheels,)

.PHONY: test lint check-env clean serve firmware-test frontend

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(PIP_LOCAL) "torch==2.13.0"
	$(PY) -m pip install --quiet $(PIP_LOCAL) -e ".[test,train]"
	@# The benchmarks (and the tests' helpers) stay out of the wheel; the dev venv sees the checkout.
	$(PY) -c 'import site, pathlib; pathlib.Path(site.getsitepackages()[0], "vascular_parkour_checkout.pth").write_text("$(CURDIR)\n")'
	@touch $(STAMP)

check-env: $(STAMP)

# The npm assets (uPlot for the dashboard, Swagger UI for /docs), pinned by package-lock.json,
# copied to vendor/.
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

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy planners models hardware backend benchmarks
	$(VENV)/bin/lint-imports

serve: $(STAMP) frontend
	$(VENV)/bin/parkour serve --rig sim

firmware-test:
	$(MAKE) -C hardware/firmware test

test: $(STAMP) lint frontend $(CHROMIUM)
	$(PY) -m pytest -q

clean:
	$(MAKE) -C hardware/firmware clean
	rm -rf frontend/node_modules frontend/vendor
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
