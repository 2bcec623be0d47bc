# One virtual environment, made on first use; torch is pinned to the CPU build on this disk.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: run test lint browser ui bench calibrate clean results
# The experiments docs/results.md reports: add one here, then `make results`.
RESULTS := table1 fingers fidelity

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/codesign method=labo fingers=3

test: lint browser
	$(PY) -m pytest -q -n auto --dist loadgroup --durations=15

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks

# Headless Chromium for the 3-D view's tests (tests/view), from Debian's package when missing.
browser:
	@command -v chromium >/dev/null || { echo "installing chromium for the view's tests"; \
	  SUDO=$$([ "$$(id -u)" = 0 ] || echo sudo); $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium >/dev/null; }

ui: $(STAMP)
	$(PY) -m codesign.tracking ui

results: $(STAMP)
	$(PY) -m codesign.report $(addprefix results/,$(RESULTS)) --out docs/results.md --readme README.md

bench: $(STAMP)
	$(PY) benchmarks/throughput.py
	$(PY) benchmarks/optimizers.py

clean:
	rm -rf $(VENV) .pytest_cache
