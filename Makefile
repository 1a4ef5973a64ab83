# Two commands on a fresh machine (Python 3.10+ and access to PyPI):
#   make demo   - bootstrap, then run the paper turbine end to end
#   make test   - bootstrap, then the whole test suite
# Bootstrapping creates .venv/ (ROS 2 Jazzy wheels + this package, editable) and an ament/colcon
# install tree in install/ so that `ros2 run wt_drivetrain <exe>` finds lib/wt_drivetrain/<exe>.
# Re-running is fast: the stamp is only remade when setup.py, setup.cfg or package.xml change.
SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(CURDIR)/$(VENV)/bin
STAMP := $(VENV)/.bootstrapped
OUT ?= out

# Every ROS process started from here stays on loopback, on a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 90 + 10 )))
export AMENT_PREFIX_PATH := $(CURDIR)/install:$(CURDIR)/$(VENV)
export PYTHONDONTWRITEBYTECODE := 1
export MPLBACKEND := Agg

.PHONY: all bootstrap demo test bench clean distclean

all: bootstrap

bootstrap: $(STAMP)

$(STAMP): setup.py setup.cfg package.xml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --disable-pip-version-check -q -e '.[ros,dev]'
	$(BIN)/colcon --log-base log build --merge-install --symlink-install --paths . \
	    --build-base build --install-base install >/dev/null
	@touch $@

demo: $(STAMP)
	@mkdir -p $(OUT)
	$(BIN)/wt-drivetrain modal config/paper.yaml --model paper --plot $(OUT)/mode_shapes_paper.png
	$(BIN)/wt-drivetrain modal config/paper.yaml --model kinematic --plot $(OUT)/mode_shapes_kinematic.png

test: $(STAMP)
	$(BIN)/python -m pytest -q -ra test

bench: $(STAMP)
	$(BIN)/python test/benchmarks/run.py --out BENCHMARKS.md

clean:
	rm -rf build log install $(OUT) .pytest_cache

distclean: clean
	rm -rf $(VENV) *.egg-info
