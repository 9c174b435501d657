# The README's two commands (`make demo`, `make test`) and the set-up they need.
# `make setup` builds .venv (tools/setup_venv.sh: pinned wheels, fix-up, interfaces, editable
# packages); it is idempotent and returns at once when nothing changed.
SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
VENV := .venv
PYTEST_ARGS ?=

.PHONY: setup demo test clean

setup:
	@bash tools/setup_venv.sh

demo: setup
	@mkdir -p runs
	$(VENV)/bin/pr-robot simulate --case case1 --plot runs/case1.png --json

# pytest exit 5 means "no tests collected": that is a failure here, not a pass.
test: setup
	@rc=0; $(VENV)/bin/python -m pytest tests $(PYTEST_ARGS) || rc=$$?; \
	if [[ $$rc == 5 ]]; then echo 'make test: FAILED: pytest collected no tests' >&2; exit 1; fi; \
	exit $$rc

clean:
	rm -rf $(VENV) build install log
