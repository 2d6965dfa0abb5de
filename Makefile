# ExACT build entry point. Every target sets up what it needs from nothing (tools/bootstrap.sh is
# idempotent: a second run with nothing changed takes well under 10 s).
SHELL := /bin/bash
.DEFAULT_GOAL := help
RUN := tools/run.sh

.PHONY: help setup build demo smoke test lint clean

help:
	@echo "make setup   venv with pinned packages + colcon build (idempotent)"
	@echo "make demo    the main job: reach closed loop over DDS + CAN against the simulated excavator"
	@echo "             (DEMO_ARGS=--retrain to train the policy first)"
	@echo "make smoke   two node processes exchanging ValveCommands over DDS"
	@echo "make test    lint + the whole test suite (what CI runs)"
	@echo "make lint    ruff"
	@echo "make clean   remove build/ install/ log/ (keeps .venv)"

setup:
	@tools/bootstrap.sh

build: setup

demo: setup
	@tools/demo.sh $(DEMO_ARGS)

smoke: setup
	@tools/smoke.sh

lint: setup
	@$(RUN) ruff check .

test: setup
	@$(RUN) ruff check .
	@$(RUN) python -m pytest -q $(PYTEST_ARGS)

clean:
	rm -rf build install log
