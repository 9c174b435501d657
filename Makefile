# The README's two commands (`make demo`, `make test`) and the set-up they need.
# `make setup` builds .venv (tools/setup_venv.sh: pinned wheels, fix-up, interfaces, editable
# packages); it is idempotent and returns at once when nothing changed.
SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
VENV := .venv
PYTEST_ARGS ?=

.PHONY: setup demo demo-keep test clean bench-setup

setup:
	@bash tools/setup_venv.sh

# The main job: a full move of case 1 through the ROS graph (pr_sim, pr_planner, pr_controller,
# pr_record as separate processes, lockstep at 1 kHz in sim time), recorded to MCAP and plotted
# from the recording. DEMO_DOMAIN picks the DDS domain (default: ROS_DOMAIN_ID if set, else 42);
# discovery stays on this host. DEMO_RUNS is where the bag and the plot go.
DEMO_DOMAIN ?= $(or $(ROS_DOMAIN_ID),42)
DEMO_RUNS ?= runs
demo: setup demo-keep
	ROS_DOMAIN_ID=$(DEMO_DOMAIN) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
	  $(VENV)/bin/pr-robot launch --case case1 --seed 0 --record $(DEMO_RUNS)/demo_case1 --json
	$(VENV)/bin/pr-robot bag info $(DEMO_RUNS)/demo_case1
	$(VENV)/bin/pr-robot bag plot $(DEMO_RUNS)/demo_case1 -o $(DEMO_RUNS)/demo_case1.png

# A bag is never overwritten: an earlier demo's bag and plot are kept under the bag's time of
# change (demo_case1.STAMP and demo_case1.STAMP.png; a plot without its bag under its own).
demo-keep:
	@mkdir -p $(DEMO_RUNS)
	@cd $(DEMO_RUNS); src=$$( [ -e demo_case1 ] && echo demo_case1 || echo demo_case1.png ); \
	if [ -e $$src ]; then stamp=$$(date -u -r $$src +%Y%m%d_%H%M%S); fi; \
	for f in demo_case1 demo_case1.png; do \
	  if [ -e $$f ]; then \
	    dest=demo_case1.$$stamp$${f#demo_case1}; \
	    if [ -e $$dest ]; then dest=demo_case1.$$stamp.$$$$$${f#demo_case1}; fi; \
	    mv $$f $$dest; echo "make demo: kept the earlier $$f as $(DEMO_RUNS)/$$dest"; \
	  fi; done

# Two passes (issue 15): every test not marked `serial` on TEST_WORKERS pytest-xdist workers (a
# test file stays on one worker: --dist loadfile; each worker reserves its own ROS domain in
# tests/conftest.py), then the `serial` tests (realtime and timing-sensitive: they must not share
# the 2 CPUs) alone. Both passes always run; make test fails if either fails. pytest exit 5 ("no
# tests collected") is a failure only when both passes collected nothing. TEST_PATHS narrows the
# run (default: the whole of tests/); TEST_WORKERS=0 runs the first pass in one process. A `-m`
# in PYTEST_ARGS replaces the serial/parallel split (both passes then run that selection).
TEST_PATHS ?= tests
TEST_WORKERS ?= 2
test: setup
	@rc1=0; rc2=0; \
	$(VENV)/bin/python -m pytest $(TEST_PATHS) -m 'not serial' -n $(TEST_WORKERS) --dist loadfile \
	  $(PYTEST_ARGS) || rc1=$$?; \
	echo "make test: parallel pass exit $$rc1; now the serial pass (tests marked serial)"; \
	$(VENV)/bin/python -m pytest $(TEST_PATHS) -m serial $(PYTEST_ARGS) || rc2=$$?; \
	if [[ $$rc1 == 5 && $$rc2 == 5 ]]; then \
	  echo 'make test: FAILED: pytest collected no tests' >&2; exit 1; fi; \
	for rc in $$rc1 $$rc2; do \
	  if [[ $$rc != 0 && $$rc != 5 ]]; then \
	    echo "make test: FAILED (parallel pass exit $$rc1, serial pass exit $$rc2)" >&2; exit $$rc; fi; \
	done

# Benchmark-only dependencies (bench/requirements.txt; CasADi + IPOPT, which the product
# set-up `make setup` also installs since the direct planner uses it, issue 15).
bench-setup: setup
	$(VENV)/bin/pip install -r bench/requirements.txt -c constraints.txt

clean:
	rm -rf $(VENV) build install log
