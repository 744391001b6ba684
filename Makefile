# The two commands of the README: `make demo` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
INTERFACES := interfaces/aerial_cap_interfaces
INTERFACES_STAMP := $(VENV)/.interfaces
INTERFACE_SOURCES := $(INTERFACES)/package.xml $(INTERFACES)/CMakeLists.txt interfaces/build_into_venv.sh \
	$(wildcard $(INTERFACES)/msg/*.msg $(INTERFACES)/srv/*.srv $(INTERFACES)/action/*.action)

# No DDS multicast off this machine, and a domain of our own (tests pick a random one per session).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell $(PYTHON) -c "import random; print(random.randint(1, 100))")

.PHONY: demo test install clean

install: $(STAMP) $(INTERFACES_STAMP)

$(STAMP): requirements.txt constraints.txt setup.py package.xml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -r requirements.txt -c constraints.txt
	$(BIN)/pip install --quiet --no-deps -e .
	# Kernels compiled now (cached on disk): the nodes then stream seconds after they start.
	$(BIN)/aerial-cap warm-up
	touch $@

# The interface package (service and action types), built with colcon into the venv's prefix.
$(INTERFACES_STAMP): $(STAMP) $(INTERFACE_SOURCES)
	interfaces/build_into_venv.sh $(VENV)
	touch $@

demo: install
	$(BIN)/aerial-cap demo --scenario pipe --out out

test: install
	$(BIN)/python -m pytest -q test

clean:
	rm -rf $(VENV) out build install log
