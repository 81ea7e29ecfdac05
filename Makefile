# robohow: `make demo` sets everything up and runs the drawer scenario headless; `make test` runs the suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
SUDO   := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
PYTEST_ARGS ?=
# the suite runs on both cores of the CI machine (pytest-xdist); PYTEST_WORKERS=0 runs it in one process
PYTEST_WORKERS ?= 2

.PHONY: demo test test-sweep setup system-deps bench clean

# System packages (Debian/Ubuntu), installed only when missing: python3-venv, a Java
# runtime for the OWL reasoner (HermiT), SWI-Prolog for the rules (knowledge/, pyswip), and
# a JDK and Maven for the OWL API profile check (ontology/owlapi: Maven fetches its jars,
# java runs its source file, which needs the JDK's compiler), and chromium for the campaign
# report's browser check (tests/test_campaign.py, through playwright).
system-deps:
	@missing=""; \
	$(PYTHON) -c "import venv, ensurepip" >/dev/null 2>&1 || missing="$$missing python3-venv python3-pip"; \
	command -v java >/dev/null 2>&1 || missing="$$missing default-jre-headless"; \
	command -v javac >/dev/null 2>&1 || missing="$$missing default-jdk-headless"; \
	command -v mvn >/dev/null 2>&1 || missing="$$missing maven"; \
	command -v swipl >/dev/null 2>&1 || missing="$$missing swi-prolog-nox"; \
	command -v chromium >/dev/null 2>&1 || missing="$$missing chromium"; \
	if [ -n "$$missing" ]; then \
	  echo "installing$$missing (apt-get)"; \
	  $(SUDO) apt-get update -q && $(SUDO) apt-get install -y --no-install-recommends $$missing; \
	fi

$(STAMP): pyproject.toml | system-deps
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e ".[test,bench,cluster]"
	@touch $(STAMP)

# The OWL API jars go to a cache outside the repo (~/.cache/robohow/owlapi); a no-op once there.
setup: system-deps $(STAMP)
	$(BIN)/python -m ontology.owl_profile --fetch

demo: setup
	$(BIN)/robohow run drawer --robot panda --seed 1 --out runs/demo --overwrite

test: setup
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) $(PYTEST_ARGS)

test-sweep: setup
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) -m sweep $(PYTEST_ARGS)

bench: setup
	$(BIN)/python benchmarks/controller_step.py --json

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis
