# bifmorph: the two commands are `make demo` and `make test`; everything
# they need is built by `make setup` (scripts/bootstrap.sh, incremental).

SHELL := /bin/bash
.SHELLFLAGS := -e -o pipefail -c
.DEFAULT_GOAL := help

ROOT := $(patsubst %/,%,$(dir $(abspath $(lastword $(MAKEFILE_LIST)))))
# Run a command with .venv and ros_ws/install sourced.
RUN := source $(ROOT)/scripts/env.sh &&
ARGS ?=
PYTEST_ARGS ?= -q -ra

.PHONY: help setup test lint demo bench soak clean distclean

help:
	@echo 'make demo       set up, then run the demo (bifmorph demo $$ARGS)'
	@echo 'make test       set up, lint (ruff), run the tests (pytest tests)'
	@echo 'make setup      create .venv, install requirements.txt, build ros_ws (incremental)'
	@echo 'make lint       ruff check'
	@echo 'make bench      python -m bifmorph_nodes.tools.bench $$ARGS'
	@echo 'make soak       python -m bifmorph_nodes.tools.soak $$ARGS'
	@echo 'make clean      remove ros_ws/build, ros_ws/install, ros_ws/log (keeps .venv)'
	@echo 'make distclean  clean, and remove .venv'

setup:
	@bash $(ROOT)/scripts/bootstrap.sh

test: setup
	@$(RUN) cd $(ROOT) && ruff check . && pytest tests $(PYTEST_ARGS)

lint: setup
	@$(RUN) cd $(ROOT) && ruff check .

demo: setup
	@$(RUN) bifmorph demo $(ARGS)

bench: setup
	@$(RUN) python -m bifmorph_nodes.tools.bench $(ARGS)

soak: setup
	@$(RUN) python -m bifmorph_nodes.tools.soak $(ARGS)

clean:
	rm -rf $(ROOT)/ros_ws/build $(ROOT)/ros_ws/install $(ROOT)/ros_ws/log

distclean: clean
	rm -rf $(ROOT)/.venv
