# primary_controller: `make demo` (set up + the paper's case end to end), `make test` (set up + tests).
# Every target keeps DDS on this machine: discovery on localhost only, and a domain id of its own.
SHELL := /bin/bash
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PYTHON312 ?= $(shell PYENV_VERSION=3.12.1 command -v python3.12 2>/dev/null || echo python3.12)

export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 90 + 10 )))
export AMENT_PREFIX_PATH := $(VENV)$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH),)
export PYENV_VERSION := 3.12.1
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: setup test demo bench lint figures clean

setup: $(STAMP)

$(STAMP): requirements.txt setup.py package.xml
	@test -x $(PY) || $(PYTHON312) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	@touch $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/flake8 primary_controller test scripts setup.py

test: $(STAMP) lint
	$(VENV)/bin/pytest -q test

demo: $(STAMP)
	$(PY) -m primary_controller.demo_run --out out

bench: $(STAMP)
	$(PY) scripts/bench.py --out out

clean:
	rm -rf build install log out .pytest_cache

# Regenerate the README's figures 3 and 4 (docs/figures) from a fresh demo run.
figures: $(STAMP)
	$(PY) -m primary_controller.demo_run --out out --update-docs docs/figures
