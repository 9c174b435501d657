# The README's two commands (`make demo`, `make test`) and the set-up they need.
# `make setup` builds .venv (tools/setup_venv.sh: pinned wheels, fix-up, interfaces, editable
# packages); it is idempotent and returns at once when nothing changed.
SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
VENV := .venv
PYTEST_ARGS ?=

.PHONY: setup demo test clean bench-setup

setup:
	@bash tools/setup_venv.sh

# The main job: a full move of case 1 through the ROS graph (pr_sim, pr_planner, pr_controller,
# pr_record as separate processes, lockstep at 1 kHz in sim time), recorded to MCAP and plotted
# from the recording. DEMO_DOMAIN picks the DDS domain; discovery stays on this host.
DEMO_DOMAIN ?= 42
demo: setup
	@mkdir -p runs
	@# a bag is never overwritten: an earlier demo bag is kept under its time of change
	@if [ -e runs/demo_case1 ]; then \
	  mv runs/demo_case1 runs/demo_case1.$$(date -u -r runs/demo_case1 +%Y%m%d_%H%M%S); fi
	ROS_DOMAIN_ID=$(DEMO_DOMAIN) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
	  $(VENV)/bin/pr-robot launch --case case1 --seed 0 --record runs/demo_case1 --json
	$(VENV)/bin/pr-robot bag info runs/demo_case1
	$(VENV)/bin/pr-robot bag plot runs/demo_case1 -o runs/demo_case1.png

# pytest exit 5 means "no tests collected": that is a failure here, not a pass.
test: setup
	@rc=0; $(VENV)/bin/python -m pytest tests $(PYTEST_ARGS) || rc=$$?; \
	if [[ $$rc == 5 ]]; then echo 'make test: FAILED: pytest collected no tests' >&2; exit 1; fi; \
	exit $$rc

# Benchmark-only dependencies (bench/requirements.txt; CasADi + IPOPT, which the product
# set-up `make setup` also installs since the direct planner uses it, issue 15).
bench-setup: setup
	$(VENV)/bin/pip install -r bench/requirements.txt -c constraints.txt

clean:
	rm -rf $(VENV) build install log
