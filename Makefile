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

.PHONY: help demo bench report studies stability sine-search test lint fmu controller-fmus masters master-algorithms deps venv clean distclean

help:
	@echo "make demo      build the FMU, compare DRTC and TVC on every scenario, write reports/paper and reports/stability"
	@echo "make report    run the paper's scenarios and write reports/paper/index.html and README.md"
	@echo "make test      build the FMU and its C++ tests, run ctest and the test suite (pytest -q)"
	@echo "make test-examples  every documented example (README, docs/), the long ones too"
	@echo "make lint      ruff: pyflakes, pycodestyle (line length 100), import order (pyproject.toml)"
	@echo "make bench     time the plant (C++ and fmpy), controllers, co-simulation: reports/performance/"
	@echo "make stability margins and largest stable Kp of the sampled speed loops: reports/stability/"
	@echo "make sine-search  the sine terrain that best meets the paper's sine claims, per plant: reports/sine-search/"
	@echo "make studies   run the two built-in sweeps (studies/*.toml) and write reports/studies/"
	@echo "make fmu       build build/fmu/HER.fmu (CMake, C++17, Eigen 3)"
	@echo "make masters   flat and rough with DRTC and TVC as SSP in every engine: reports/masters/"
	@echo "make master-algorithms  each master algorithm vs a converged reference: reports/master-algorithms/"
	@echo "make controller-fmus  build build/fmu/DRTC.fmu and TVC.fmu from controllers/ (pythonfmu)"
	@echo "make check-native  ASan+UBSan FMU (build/asan): ctest, FMU tests and a fuzz run under it; valgrind"
	@echo "make fuzz      long API fuzz campaign against the ASan FMU (FUZZ_EXAMPLES=$(FUZZ_EXAMPLES))"
	@echo "make robustness-report  check-native + master/CLI fault tests -> reports/robustness/README.md"
	@echo "make wheel     python -m build: the sdist and the linux_x86_64 wheel (FMUs and her-hil inside) in build/dist"
	@echo "make wheel-test  install the wheel into a fresh venv under /tmp; bounded runs equal the checkout's bit for bit"
	@echo "make docs     the documentation site (Sphinx, warnings as errors): build/docs/html/index.html"
	@echo "make win64     HER.dll, fmi3/HER.dll, HERControl.dll (MinGW-w64) and the FMUs with them: build/fmu/win64"
	@echo "make win64-test  the DLLs under Wine (cross-built C host): a closed loop compared with Linux's"
	@echo "make repro     build fmu/ again in build/repro and check that the FMUs and her-hil are byte-identical"
	@echo "make cross     cross-build the FMU and the C++ tests for aarch64 (g++-aarch64-linux-gnu): build/cross/aarch64"
	@echo "make cross-test  the aarch64 C++ tests and a closed loop under qemu-user, compared with the x86-64 build"
	@echo "make fmu3-multi  build/fmu/fmi3-multi/HER.fmu: the FMI 3.0 FMU with x86_64-linux and aarch64-linux binaries"
	@echo "make cross-report  cross-test with -ffp-contract=off and =fast: reports/target/README.md"
	@echo "make bus-report  the CAN FD bench <-> ECU bus: load, quantisation, latency vs stability, frame loss: reports/bus/"
	@echo "make deps      install libeigen3-dev, cmake, g++ with apt-get when missing"
	@echo "make venv      create .venv and pip install -e .[test]"
	@echo "make reference regenerate tests/reference/ (committed reference results) after an intended change"
	@echo "make mutate    mutation testing (mutmut + C++ plant mutants): reports/mutation/README.md"
	@echo "make clean     remove build/ and caches;  make distclean  also removes .venv"

demo: fmu venv
	$(VENV)/bin/her-cosim demo
	$(VENV)/bin/her-cosim report
	$(VENV)/bin/her-cosim stability flat rough --out reports/stability

report: fmu venv
	$(VENV)/bin/her-cosim report

stability: fmu venv
	$(VENV)/bin/her-cosim stability flat rough --out reports/stability

# The sine terrain that best meets the paper's sine claims, on every plant variant (docs/model.md).
sine-search: fmu venv
	$(VENV)/bin/her-cosim sine-search --jobs $(JOBS) --out reports/sine-search

test: fmu venv controller-fmus
	ctest --test-dir build/cmake --output-on-failure
	$(PY) -m pytest -q

lint: venv
	$(VENV)/bin/ruff check .

# Every documented example (README.md, docs/*.md), the long ones too (make test skips those).
.PHONY: test-examples
test-examples: fmu venv controller-fmus
	HER_LONG_EXAMPLES=1 $(PY) -m pytest -q -s -p no:cacheprovider tests/test_docs_examples.py

# Benchmarks: writes reports/performance/README.md and results.json (machine and date inside).
bench: fmu venv
	$(VENV)/bin/her-cosim bench --out reports/performance

# The built-in robustness studies: tables in build/studies/NAME (resumed if interrupted), summary in reports/studies.
# --native: the C++ laws on her-hil (the same table as drtc/tvc, tests/test_sweep_native.py), about 2x faster.
STUDIES := rough_terrains mu_mismatch
studies: fmu venv
	for s in $(STUDIES); do $(VENV)/bin/her-cosim sweep studies/$$s.toml --native --workers $(JOBS) --out build/studies/$$s || exit 1; done
	$(VENV)/bin/her-cosim sweep-report $(addprefix build/studies/,$(STUDIES)) --out reports/studies

# System packages, only those missing; apt-get update only when a first install attempt fails.
deps:
	@missing=""; \
	[ -f /usr/include/eigen3/Eigen/Dense ] || missing="$$missing libeigen3-dev"; \
	command -v cmake >/dev/null 2>&1 || missing="$$missing cmake"; \
	command -v g++ >/dev/null 2>&1 || missing="$$missing g++"; \
	$(PYTHON) -c 'import venv, ensurepip' >/dev/null 2>&1 || missing="$$missing python3-venv"; \
	dpkg -s libtbb12 >/dev/null 2>&1 || missing="$$missing libtbb12"; \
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

# DRTC.fmu and TVC.fmu from the classes in controllers/ (rebuilt only when a source or HER.fmu is newer).
# The same SSPs in every engine (her, libcosim, fmpy, Ecos, an FMU container): reports/masters/.
masters: fmu venv controller-fmus
	$(VENV)/bin/her-cosim masters-report --out reports/masters

# Every master algorithm against a converged reference per scenario: reports/master-algorithms/.
master-algorithms: fmu venv controller-fmus
	$(VENV)/bin/her-cosim master-algorithms-report --out reports/master-algorithms

controller-fmus: fmu venv
	$(PY) -c 'from her_cosim.controller_fmu import controller_fmu_path as p; [print(p(law)) for law in ("drtc", "tvc")]'

# ---- robustness: sanitizers, valgrind, fuzzing --------------------------------------------------------
.PHONY: check-native asan fuzz robustness-report
ASAN_DIR      := build/asan
ASAN_FMU      := $(CURDIR)/$(ASAN_DIR)/fmu/HER.fmu
ASAN_FMU3     := $(CURDIR)/$(ASAN_DIR)/fmu/fmi3/HER.fmu
FUZZ_EXAMPLES ?= 3000
CHECK_FUZZ_EXAMPLES ?= 150
# libasan must be the first library of the Python process that loads the ASan HER.so.
ASAN_RUN = LD_PRELOAD="$$(g++ -print-file-name=libasan.so)" ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 \
           UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 HER_FMU=$(ASAN_FMU) HER_FMU3=$(ASAN_FMU3)
ASAN_TESTS := tests/test_fmu_api.py tests/test_fmu_errors.py tests/test_robustness_fmu.py tests/test_robustness_fuzz.py tests/test_robustness_fuzz_me.py \
              tests/test_fmi3.py tests/test_robustness_fuzz3.py

asan: deps
	cmake -S fmu -B $(ASAN_DIR) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHER_SANITIZE=ON -DHER_FMU_DIR=$(ASAN_FMU:/HER.fmu=)
	cmake --build $(ASAN_DIR) -j$(JOBS)

# ctest under ASan+UBSan (leak checking on), the FMU suites and a bounded fuzz run with the ASan HER.so,
# then valgrind memcheck on a full scenario run with the Release FMU.
check-native: asan fmu venv
	@command -v valgrind >/dev/null 2>&1 || { $(APT) install valgrind || { $(APT) update && $(APT) install valgrind; }; }
	ctest --test-dir $(ASAN_DIR) --output-on-failure
	$(ASAN_RUN) HER_FUZZ_EXAMPLES=$(CHECK_FUZZ_EXAMPLES) $(PY) -m pytest -q -p no:cacheprovider $(ASAN_TESTS)
	HER_VALGRIND=1 $(PY) -m pytest -q -p no:cacheprovider tests/test_robustness_valgrind.py

# FMI 2.0: FUZZ_EXAMPLES sequences of each of the CS fuzzer (~170 calls each) and the ME fuzzer (~500 calls each,
# mostly well-formed evaluations), about 2e6 calls; FMI 3.0: sequences until FUZZ_CALLS calls were made.
FUZZ_CALLS ?= 1000000
fuzz: asan venv
	$(ASAN_RUN) HER_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(PY) -m pytest -q -s -p no:cacheprovider tests/test_robustness_fuzz.py tests/test_robustness_fuzz_me.py
	$(ASAN_RUN) HER_FUZZ_CALLS=$(FUZZ_CALLS) $(PY) -m pytest -q -s -p no:cacheprovider tests/test_robustness_fuzz3.py

ROBUSTNESS_LOG := $(CURDIR)/build/robustness/log.jsonl
robustness-report: asan fmu venv
	rm -f $(ROBUSTNESS_LOG) && mkdir -p $(dir $(ROBUSTNESS_LOG))
	HER_ROBUSTNESS_LOG=$(ROBUSTNESS_LOG) $(MAKE) check-native CHECK_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES)
	HER_ROBUSTNESS_LOG=$(ROBUSTNESS_LOG) $(PY) -m pytest -q -p no:cacheprovider tests/test_robustness_master.py
	$(PY) tools/robustness_report.py $(ROBUSTNESS_LOG) reports/robustness/README.md

clean:
	rm -rf build .pytest_cache .hypothesis .benchmarks
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -print0 | xargs -0 rm -rf

distclean: clean
	rm -rf $(VENV)

# ---- aarch64 target: cross build with Debian's g++-aarch64-linux-gnu, tests under qemu-user -----------
.PHONY: cross cross-deps cross-test
CROSS_ARCH      := aarch64
CROSS_DIR       ?= build/cross/$(CROSS_ARCH)
CROSS_TOOLCHAIN := $(CURDIR)/fmu/cmake/$(CROSS_ARCH)-linux-gnu.cmake
CROSS_CXX       ?= $(CROSS_ARCH)-linux-gnu-g++
CROSS_QEMU      ?= qemu-$(CROSS_ARCH)
CROSS_SYSROOT   := /usr/$(CROSS_ARCH)-linux-gnu
# off: the same arithmetic as the x86-64 build (see the toolchain file); fast: fused multiply-adds.
CROSS_FP_CONTRACT ?= off

# Installs the cross compiler and qemu-user when missing; if that fails, says what to install.
cross-deps:
	@missing=""; \
	command -v $(CROSS_CXX) >/dev/null 2>&1 || missing="$$missing g++-$(CROSS_ARCH)-linux-gnu"; \
	command -v $(CROSS_QEMU) >/dev/null 2>&1 || missing="$$missing qemu-user"; \
	if [ -n "$$missing" ]; then \
	  echo "apt-get install$$missing"; \
	  $(APT) install $$missing || { $(APT) update && $(APT) install $$missing; } || \
	    { echo "make cross: the $(CROSS_ARCH) cross toolchain is missing; install it with: apt-get install$$missing" >&2; exit 1; }; \
	fi

# HER.so, the model description (generated under qemu), the packed FMU and the C++ tests for aarch64.
cross: deps cross-deps
	cmake -S fmu -B $(CROSS_DIR) -DCMAKE_TOOLCHAIN_FILE=$(CROSS_TOOLCHAIN) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) \
	      -DHER_FP_CONTRACT=$(CROSS_FP_CONTRACT) -DHER_FMU_DIR=$(CURDIR)/$(CROSS_DIR)/fmu
	cmake --build $(CROSS_DIR) -j$(JOBS) --target all her_tests

# The C++ tests under qemu-aarch64; then, from the x86-64 build and from the aarch64 one under qemu, the
# same plant trajectory (FMI API, fixed torques, 4 s) and the same unpaced closed loop (her-hil with HER.so
# and HERControl.so, DRTC on rough, CROSS_LOOP_T s; then again on the extended plant of docs/model.md),
# compared column by column. CROSS_MAX_REL is relative
# to each column's largest magnitude: with -ffp-contract=off the closed loop is bit-identical and the
# plant trajectory differs only in wheelI.V (libm's hypot, 1 ulp: 1.5e-16), so 2e-14 is ~100x that.
CROSS_MAX_REL ?= 2e-14
CROSS_COMPARE_ARGS ?=
CROSS_LOOP_T ?= 4
CROSS_LOOP_CFG = $(CROSS_DIR)/loop/rough.cfg
CROSS_LOOP_EXT_CFG = $(CROSS_DIR)/loop/rough-extended.cfg
cross-test: cross fmu venv
	ctest --test-dir $(CROSS_DIR) --output-on-failure
	build/cmake/plant_trajectory $(CROSS_DIR)/trajectory-x86_64.csv
	$(CROSS_QEMU) -L $(CROSS_SYSROOT) $(CROSS_DIR)/plant_trajectory $(CROSS_DIR)/trajectory-$(CROSS_ARCH).csv
	$(PY) tools/cross_compare.py $(CROSS_DIR)/trajectory-x86_64.csv $(CROSS_DIR)/trajectory-$(CROSS_ARCH).csv \
	      --json $(CROSS_DIR)/trajectory-compare.json --max-rel $(CROSS_MAX_REL) \
	      --label "plant, x86-64 vs $(CROSS_ARCH) (qemu): " --title="plant alone, fixed torques" $(CROSS_COMPARE_ARGS)
	mkdir -p $(CROSS_DIR)/loop
	$(VENV)/bin/her-cosim hil rough --controller drtc-native --set t_end=$(CROSS_LOOP_T) --write-config $(CROSS_LOOP_CFG)
	build/hil/her-hil $(CROSS_LOOP_CFG) out=$(CURDIR)/$(CROSS_DIR)/loop-x86_64.csv > $(CROSS_DIR)/loop-x86_64.json
	$(CROSS_QEMU) -L $(CROSS_SYSROOT) $(CROSS_DIR)/hil/her-hil $(CROSS_LOOP_CFG) plant_binary=$(CURDIR)/$(CROSS_DIR)/HER.so \
	      controller_binary=$(CURDIR)/$(CROSS_DIR)/control/HERControl.so out=$(CURDIR)/$(CROSS_DIR)/loop-$(CROSS_ARCH).csv \
	      > $(CROSS_DIR)/loop-$(CROSS_ARCH).json
	$(PY) tools/cross_compare.py $(CROSS_DIR)/loop-x86_64.csv $(CROSS_DIR)/loop-$(CROSS_ARCH).csv \
	      --json $(CROSS_DIR)/loop-compare.json --max-rel $(CROSS_MAX_REL) \
	      --label "closed loop (her-hil, DRTC, rough), x86-64 vs $(CROSS_ARCH) (qemu): " \
	      --title="closed loop: her-hil + HERControl (DRTC) on rough, $(CROSS_LOOP_T) s" $(CROSS_COMPARE_ARGS)
	$(VENV)/bin/her-cosim hil rough --controller drtc-native --set t_end=$(CROSS_LOOP_T) \
	      --set plant.wheel.model=inertial --set plant.motor.model=dc --write-config $(CROSS_LOOP_EXT_CFG)
	build/hil/her-hil $(CROSS_LOOP_EXT_CFG) out=$(CURDIR)/$(CROSS_DIR)/loop-ext-x86_64.csv > $(CROSS_DIR)/loop-ext-x86_64.json
	$(CROSS_QEMU) -L $(CROSS_SYSROOT) $(CROSS_DIR)/hil/her-hil $(CROSS_LOOP_EXT_CFG) plant_binary=$(CURDIR)/$(CROSS_DIR)/HER.so \
	      controller_binary=$(CURDIR)/$(CROSS_DIR)/control/HERControl.so out=$(CURDIR)/$(CROSS_DIR)/loop-ext-$(CROSS_ARCH).csv \
	      > $(CROSS_DIR)/loop-ext-$(CROSS_ARCH).json
	$(PY) tools/cross_compare.py $(CROSS_DIR)/loop-ext-x86_64.csv $(CROSS_DIR)/loop-ext-$(CROSS_ARCH).csv \
	      --json $(CROSS_DIR)/loop-ext-compare.json --max-rel $(CROSS_MAX_REL) \
	      --label "closed loop, extended plant (inertial wheels, DC drives), x86-64 vs $(CROSS_ARCH) (qemu): " \
	      --title="closed loop, extended plant: her-hil + HERControl (DRTC) on rough, $(CROSS_LOOP_T) s" $(CROSS_COMPARE_ARGS)

# reports/target/README.md: the comparison with -ffp-contract=off (the default) and with fast (FMA).
.PHONY: cross-report
cross-report:
	mkdir -p reports/target
	printf '# aarch64 target against x86-64\n\nGenerated by `make cross-report`: `make cross-test` with the default `-ffp-contract=off` and with `CROSS_FP_CONTRACT=fast` (fused multiply-adds, `build/cross/aarch64-fma`). The aarch64 binaries run under qemu-user; the x86-64 ones natively. Runs: `plant_trajectory` (the plant alone, 4 s, `sine` terrain, T1 = T2 = 40 + 30 sin(pi t) N.m, FMI 2.0 API) and `her-hil` (HER.so + HERControl.so, DRTC, `rough`, 4 s, unpaced). Relative differences are to the column'"'"'s largest magnitude.\n\n' > reports/target/README.md
	$(MAKE) cross-test CROSS_COMPARE_ARGS="--markdown reports/target/README.md --section='-ffp-contract=off (default)'"
	$(MAKE) cross-test CROSS_FP_CONTRACT=fast CROSS_DIR=build/cross/$(CROSS_ARCH)-fma CROSS_MAX_REL=1 \
	        CROSS_COMPARE_ARGS="--markdown reports/target/README.md --section='-ffp-contract=fast (FMA)'"

# The CAN FD bus: signal scaling, bus load, float vs quantised signals, latency vs the stability prediction,
# frame loss (two-process runs on 127.0.0.1): reports/bus/README.md, results.json, figures.
.PHONY: bus-report
bus-report: fmu venv
	$(VENV)/bin/her-cosim bus-report --out reports/bus

# The FMI 3.0 plant FMU for two platforms in one archive: the host's x86_64-linux binary and the aarch64-linux one
# of the cross build (make cross-test runs its C++ tests, test_fmi3_glue among them, under qemu-user).
.PHONY: fmu3-multi
FMU3_MULTI := $(CURDIR)/build/fmu/fmi3-multi/HER.fmu
fmu3-multi: fmu cross venv
	$(PY) tools/fmu_platforms.py build/fmu/fmi3/HER.fmu $(FMU3_MULTI) aarch64-linux=$(CROSS_DIR)/fmi3/HER.so
	HER_FMU3_MULTI=$(FMU3_MULTI) $(PY) -m pytest -q -p no:cacheprovider tests/test_fmi3_platforms.py

# ---- the documentation site ----------------------------------------------------------------------------
# Sphinx (docs/conf.py) with warnings as errors into build/docs/html: the docs/*.md pages, the FMU reference
# from the built FMUs' modelDescription.xml and the API reference from the docstrings (tools/docs_generate.py),
# a copy of reports/. Then the internal links, checked offline, and tests/test_docs_site.py: the index in
# headless Chromium (installed when missing), the FMU reference against the FMUs.
.PHONY: docs docs-deps
DOCS_HTML  := build/docs/html
DOCS_STAMP := $(VENV)/.docs-stamp
docs-deps:
	@command -v chromium >/dev/null 2>&1 || { echo "apt-get install chromium"; \
	  $(APT) install chromium || { $(APT) update && $(APT) install chromium; }; }
$(DOCS_STAMP): pyproject.toml | $(STAMP)
	$(PY) -m pip install -q --progress-bar off -e '.[test,docs]'
	touch $@
docs: fmu venv docs-deps $(DOCS_STAMP)
	$(PY) -m sphinx -b html -W --keep-going -q -d build/docs/doctrees docs $(DOCS_HTML)
	$(PY) tools/docs_generate.py $(DOCS_HTML)
	HER_DOCS_HTML=$(CURDIR)/$(DOCS_HTML) $(PY) -m pytest -q -p no:cacheprovider tests/test_docs_site.py
	@echo "make docs: $(DOCS_HTML)/index.html"

# ---- Windows: the DLLs cross-built with MinGW-w64, loaded under Wine -------------------------------------
# HER.dll (FMI 2.0), fmi3/HER.dll and HERControl.dll with x86_64-w64-mingw32-g++-posix (posix threads for
# std::mutex; linked statically, so they import only Windows' own DLLs) into build/win64; then the FMUs
# with binaries/win64 (FMI 2.0) or binaries/x86_64-windows (FMI 3.0) beside the Linux ones: build/fmu/win64/.
# win64-test runs the C host tests/c_host/fmi2_loop_host.c, cross-built, under Wine on the DLLs and natively
# on the .so files: the same closed loop (DRTC on rough), compared column by column (tests/test_win64.py).
.PHONY: win64 win64-deps win64-test
WIN64_DIR       := build/win64
WIN64_TOOLCHAIN := $(CURDIR)/fmu/cmake/x86_64-w64-mingw32.cmake
WIN64_FMU_DIR   := $(CURDIR)/build/fmu/win64
win64-deps:
	@missing=""; \
	command -v x86_64-w64-mingw32-g++-posix >/dev/null 2>&1 || missing="$$missing g++-mingw-w64-x86-64-posix"; \
	command -v x86_64-w64-mingw32-gcc-posix >/dev/null 2>&1 || missing="$$missing gcc-mingw-w64-x86-64-posix"; \
	{ command -v wine64 || command -v wine; } >/dev/null 2>&1 || missing="$$missing wine64"; \
	if [ -n "$$missing" ]; then \
	  echo "apt-get install$$missing"; \
	  $(APT) install $$missing || { $(APT) update && $(APT) install $$missing; } || \
	    { echo "make win64: the MinGW-w64 toolchain or Wine is missing; install them with: apt-get install$$missing" >&2; exit 1; }; \
	fi

win64: deps win64-deps fmu venv
	cmake -S fmu -B $(WIN64_DIR) -DCMAKE_TOOLCHAIN_FILE=$(WIN64_TOOLCHAIN) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) \
	      -DHER_BUILD_TESTS=OFF -DHER_FMU_DIR=$(CURDIR)/$(WIN64_DIR)/fmu
	cmake --build $(WIN64_DIR) -j$(JOBS) --target HER HER3 HERControl
	$(PY) tools/fmu_platforms.py build/fmu/HER.fmu $(WIN64_FMU_DIR)/HER.fmu win64=$(WIN64_DIR)/HER.dll
	$(PY) tools/fmu_platforms.py build/fmu/fmi3/HER.fmu $(WIN64_FMU_DIR)/fmi3/HER.fmu x86_64-windows=$(WIN64_DIR)/fmi3/HER.dll
	$(PY) tools/fmu_platforms.py build/fmu/HERControl.fmu $(WIN64_FMU_DIR)/HERControl.fmu win64=$(WIN64_DIR)/control/HERControl.dll

win64-test: win64
	HER_WIN64_FMU_DIR=$(WIN64_FMU_DIR) $(PY) -m pytest -q -p no:cacheprovider tests/test_win64.py

# ---- reproducible builds -------------------------------------------------------------------------------
# A second CMake build in another folder (no C++ tests) must give FMUs and her-hil byte-identical to
# build/'s: fixed zip timestamps and member order (her_cosim/fmu_archive.py), no paths or dates in the
# binaries. tests/test_fmu_archive.py checks the packing, the controller FMUs and export-ssp.
.PHONY: repro
REPRO_DIR := build/repro
repro: fmu
	cmake -S fmu -B $(REPRO_DIR) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) -DHER_BUILD_TESTS=OFF -DHER_FMU_DIR=$(CURDIR)/$(REPRO_DIR)/fmu
	cmake --build $(REPRO_DIR) -j$(JOBS) --target HER_fmu HER3_fmu control_fmu her-hil
	for f in fmu/HER.fmu fmu/fmi3/HER.fmu fmu/HERControl.fmu hil/her-hil; do \
	  cmp build/$$f $(REPRO_DIR)/$$f || { echo "make repro: build/$$f differs from $(REPRO_DIR)/$$f" >&2; exit 1; }; \
	done
	@echo "make repro: the FMUs and her-hil of two builds are byte-identical"

# ---- the wheel -------------------------------------------------------------------------------------------
# python -m build: the sdist, then the wheel built from it (scikit-build-core drives fmu/, pyproject.toml)
# into build/dist. wheel-test installs the wheel into a fresh venv under /tmp and compares bounded runs there
# (Python master FMI 2.0/3.0, her-hil) with the checkout's, bit for bit (tools/wheel_check.py).
.PHONY: wheel wheel-test
WHEEL_DIR := build/dist
WHEEL_T_END ?= 2
wheel: venv
	rm -rf $(WHEEL_DIR)
	$(PY) -m build -o $(WHEEL_DIR)
wheel-test: wheel fmu
	$(PY) tools/wheel_check.py $(WHEEL_DIR)/her_cosim-*-py3-none-linux_x86_64.whl --checkout $(VENV)/bin/her-cosim --t-end $(WHEEL_T_END)

# ---- reference results and mutation testing ---------------------------------------------------------
.PHONY: reference mutate
# Regenerate tests/reference/ (the runs test_reference.py and test_claims*.py compare with) after an
# intended change of results; review the diff before committing it.
reference: fmu venv
	$(PY) tests/reference_runs.py --out tests/reference

# Mutation testing (not part of make test): mutmut over controllers/, metrics and claims (the fast tests
# calling each mutated function), then the hand-written C++ plant mutants on a copy of fmu/; writes
# reports/mutation/README.md. MUTATE_EXAMPLES: hypothesis examples per property test and mutant.
MUTATE_EXAMPLES ?= 10
mutate: fmu venv
	$(PY) -m pip install -q --progress-bar off -e '.[test,mutate]'
	rm -rf build/mutants
	HER_PROPERTY_EXAMPLES=$(MUTATE_EXAMPLES) $(VENV)/bin/mutmut run --max-children $(JOBS) > build/mutmut.log 2>&1 || { tail -c 3000 build/mutmut.log; exit 1; }
	$(PY) tools/mutate_cxx.py --out build/mutate-cxx/results.json --jobs $(JOBS)
	$(PY) tools/mutate_report.py --cxx build/mutate-cxx/results.json --out reports/mutation
