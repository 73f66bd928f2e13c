# her-cosim: the targets a newcomer needs. `make demo` and `make test` set everything up themselves
# on a fresh Debian machine (as root, or with sudo): system packages, .venv, the FMU.

SHELL  := /bin/bash
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
SUDO   := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
BUILD_TYPE ?= Release
JOBS   ?= 2
APT    := $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get -y -q

.PHONY: help demo bench report test fmu deps venv clean distclean

help:
	@echo "make demo      build the FMU, drive on the 0.2 slope, then write the paper report (make report)"
	@echo "make report    run the paper's scenarios and write reports/paper/index.html and README.md"
	@echo "make test      build the FMU and run the test suite (pytest -q)"
	@echo "make bench     time the plant (C++ and fmpy), controllers, co-simulation: reports/performance/"
	@echo "make fmu       build build/fmu/HER.fmu (CMake, C++17, Eigen 3)"
	@echo "make deps      install libeigen3-dev, cmake, g++ with apt-get when missing"
	@echo "make venv      create .venv and pip install -e .[test]"
	@echo "make clean     remove build/ and caches;  make distclean  also removes .venv"

demo: fmu venv
	$(VENV)/bin/her-cosim demo
	$(VENV)/bin/her-cosim report

report: fmu venv
	$(VENV)/bin/her-cosim report

test: fmu venv
	$(PY) -m pytest -q

# Benchmarks (issue 6): writes reports/performance/README.md and results.json (machine and date inside).
bench: fmu venv
	$(PY) -m her_cosim.bench --out reports/performance

# System packages, only those missing; apt-get update only when a first install attempt fails.
deps:
	@missing=""; \
	[ -f /usr/include/eigen3/Eigen/Dense ] || missing="$$missing libeigen3-dev"; \
	command -v cmake >/dev/null 2>&1 || missing="$$missing cmake"; \
	command -v g++ >/dev/null 2>&1 || missing="$$missing g++"; \
	$(PYTHON) -c 'import venv, ensurepip' >/dev/null 2>&1 || missing="$$missing python3-venv"; \
	if [ -n "$$missing" ]; then \
	  echo "apt-get install$$missing"; \
	  $(APT) install $$missing || { $(APT) update && $(APT) install $$missing; }; \
	fi

venv: $(STAMP)

# Re-run pip only when pyproject.toml changes.
$(STAMP): pyproject.toml | deps
	[ -x $(PY) ] || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --progress-bar off -e '.[test]'
	touch $@

fmu: deps
	cmake -S fmu -B build/cmake -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) -DHER_FMU_DIR=$(CURDIR)/build/fmu
	cmake --build build/cmake -j$(JOBS)

clean:
	rm -rf build .pytest_cache .hypothesis .benchmarks
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -print0 | xargs -0 rm -rf

distclean: clean
	rm -rf $(VENV)
