# The two commands of the README: `make demo` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# No DDS multicast off this machine, and a domain of our own (tests pick a random one per session).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell $(PYTHON) -c "import random; print(random.randint(1, 100))")

.PHONY: demo test install clean

install: $(STAMP)

$(STAMP): requirements.txt constraints.txt setup.py package.xml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -r requirements.txt -c constraints.txt
	$(BIN)/pip install --quiet --no-deps -e .
	# Kernels compiled now (cached on disk): the nodes then stream seconds after they start.
	$(BIN)/aerial-cap warm-up
	touch $@

demo: $(STAMP)
	$(BIN)/aerial-cap demo --scenario pipe --out out

test: $(STAMP)
	$(BIN)/python -m pytest -q test

clean:
	rm -rf $(VENV) out build install log
