# The two commands of the README. Each target first runs scripts/bootstrap.sh, which creates the
# venv with the pinned packages and builds the workspace only when they are missing or out of date.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
BOOT := . scripts/bootstrap.sh &&
SCENARIO ?= DSW
POLICY ?= mlp
OUT ?=

.PHONY: demo test lint setup clean

## demo: closed-loop Dry-Snow-Wet landing through the ROS graph; report in a fresh out/landing/<UTC time>/
## (linked as out/landing/latest), or in OUT=DIR (new or empty)
demo:
	$(BOOT) python scripts/run_landing.py --scenario $(SCENARIO) --policy $(POLICY) $(if $(OUT),--out $(OUT))

## test: ruff, then every test (pure core and ROS graph)
test: lint
	$(BOOT) python -m pytest

lint:
	$(BOOT) ruff check . && ruff format --check .

setup:
	$(BOOT) true

clean:
	rm -rf build install log .stamps
