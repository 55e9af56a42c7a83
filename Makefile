# nidmpc: `make demo` runs the main job, `make test` the whole suite. Each sets up what it needs
# (Debian packages, a virtual environment in .venv, the build) and skips what is already done.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMPS := build/stamps
CTEST_BUILD := build/ctest
SOURCES := $(shell find cpp firmware_sim python cmake -type f -not -name '*.so' \
             -not -path '*/__pycache__/*' 2>/dev/null) CMakeLists.txt pyproject.toml
OUT ?= out
FUZZ_BUILD := build/fuzz
FUZZER := $(FUZZ_BUILD)/parser_fuzzer
FUZZ_SECONDS ?= 60
# The venv's cmake, ninja and tools first: a bare machine has no system ninja.
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: demo test test-cpp test-cpp-native test-cross test-python test-python-offline \
  test-python-realtime test-fuzz fuzz fuzz-corpus lint bench setup clean stubs

# First a Robotarium-style script of six robots on emulated boards, the fixed NID against PMPC
# (out/robotarium: table and l per robot); then the paper's ellipse through the whole stack
# (emulated boards on ptys, JSON protocol, tracker), static l* against PMPC, and the paper's
# Sec. V experiment in-process.
demo: $(STAMPS)/install
	$(PY) examples/robotarium_demo.py --output $(OUT)/robotarium
	$(VENV)/bin/nidmpc run --emulate 2 --compare static,pmpc_paper --time-scale 4 --duration 63 \
	  --output $(OUT)/run --overwrite
	$(VENV)/bin/nidmpc paper --output $(OUT)/paper --overwrite

# The two cross-build tests (ARM toolchains and qemu, about 3 minutes of both cores) run first,
# alone. The real-time Python tests, which mostly wait, run next, and beside them, at the lowest
# priority (which the scheduler runs only where nothing else wants a core), the offline Python
# tests (in-process, CPU only) and the 60 s fuzz run; their logs are printed after. A failure of
# any part fails the target.
CROSS_TESTS := ^packaging\.Cross\.
IDLE := $(shell chrt --idle 0 true 2>/dev/null && echo chrt --idle 0)
# The package and the C++ test tree build side by side first (each fills the other's idle time:
# pip's downloads, the last long source of each build).
test:
	@$(MAKE) --no-print-directory -j2 $(STAMPS)/install $(STAMPS)/ctest-build
	@$(MAKE) --no-print-directory lint test-cpp-native
	@status=0; $(MAKE) --no-print-directory test-cross || status=$$?; \
	mkdir -p $(FUZZ_BUILD); \
	$(IDLE) nice -n 19 $(MAKE) --no-print-directory test-python-offline \
	  > $(CTEST_BUILD)/offline.log 2>&1 & offline=$$!; \
	$(IDLE) nice -n 19 $(MAKE) --no-print-directory test-fuzz > $(FUZZ_BUILD)/fuzz.log 2>&1 & fuzz=$$!; \
	$(MAKE) --no-print-directory test-python-realtime || status=$$((status ? status : 2)); \
	wait $$offline || status=$$((status ? status : 2)); \
	echo "---- offline Python tests ($(CTEST_BUILD)/offline.log) ----"; cat $(CTEST_BUILD)/offline.log; \
	wait $$fuzz || status=$$((status ? status : 2)); \
	echo "---- fuzz run ($(FUZZ_BUILD)/fuzz.log) ----"; cat $(FUZZ_BUILD)/fuzz.log; \
	exit $$status

setup: $(STAMPS)/install $(STAMPS)/ctest-build

$(STAMPS)/system: scripts/setup-system.sh
	@mkdir -p $(STAMPS)
	scripts/setup-system.sh
	@touch $@

$(STAMPS)/venv: $(STAMPS)/system
	@mkdir -p $(STAMPS)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "scikit-build-core>=0.10" "pybind11>=2.12" "cmake>=3.24" "ninja>=1.11"
	@touch $@

$(STAMPS)/install: $(STAMPS)/venv $(SOURCES)
	$(PY) -m pip install -q --no-build-isolation ".[dev,robotarium,symbolic,cluster]"
	@touch $@

$(STAMPS)/ctest-build: $(STAMPS)/venv $(SOURCES) $(shell find tests/cpp tests/packaging -type f)
	$(VENV)/bin/cmake -S . -B $(CTEST_BUILD) -G Ninja -DNIDMPC_BUILD_TESTS=ON -DNIDMPC_TEST_UNITY=ON \
	  -DNIDMPC_BUILD_PYTHON=OFF -DCMAKE_BUILD_TYPE=Release
	$(VENV)/bin/cmake --build $(CTEST_BUILD) -j2
	@touch $@

test-cpp: $(STAMPS)/ctest-build
	$(VENV)/bin/ctest --test-dir $(CTEST_BUILD) --output-on-failure -j2 --no-tests=error

test-cpp-native: $(STAMPS)/ctest-build
	$(VENV)/bin/ctest --test-dir $(CTEST_BUILD) --output-on-failure -j2 --no-tests=error \
	  -E '$(CROSS_TESTS)'

# Needs the native controller's trace, which test-cpp-native's packaging test writes.
test-cross: $(STAMPS)/ctest-build
	$(IDLE) nice -n 19 $(VENV)/bin/ctest --test-dir $(CTEST_BUILD) --output-on-failure -j2 \
	  --no-tests=error -R '$(CROSS_TESTS)' -FA nidmpc_native_controller

# rps 2.1 (the Robotarium simulator), when a copy sits beside the checkout, for the tests that
# judge examples/rps2 by rps's own counters; without it those tests are skipped.
RPS_PATH ?= $(wildcard $(abspath ../shared/reference/rps-2.1.0))

# The Python suite in two parts: the offline tests (in-process and CPU only: no emulator, broker,
# board or real-time loop, so other work beside them only slows them down) and the rest.
# `make test-python` runs both.
OFFLINE_TESTS := $(addprefix tests/python/test_,analysis.py bindings.py check.py control.py \
  driver_checks.py errors.py examples_own_problem.py examples_rps2.py experiments_executor.py \
  experiments_paper.py log.py loop_tick.py network_wire.py plant_euler.py plant_sim.py \
  profiles.py robotarium_classic.py robotarium_examples.py robotarium_rps.py \
  robotarium_rps21.py robotarium_safe_pmpc.py shims.py stubs.py symbolic.py)
PYTEST := NIDMPC_REQUIRE_EMULATOR=1 MPLBACKEND=Agg $(if $(RPS_PATH),NIDMPC_RPS_PATH=$(RPS_PATH)) \
  $(PY) -m pytest -q --durations=15

test-python: test-python-offline test-python-realtime

test-python-offline: $(STAMPS)/install
	$(PYTEST) $(OFFLINE_TESTS)

test-python-realtime: $(STAMPS)/install
	$(PYTEST) $(addprefix --ignore=,$(OFFLINE_TESTS))

# The emulator's parser under libFuzzer with ASan and UBSan (Debian's clang 14), built in
# $(FUZZ_BUILD); `make fuzz FUZZ_SECONDS=N` runs it N seconds from the committed seeds (new inputs
# go to $(FUZZ_BUILD)/corpus) and fails on any crash, sanitizer report, leak or timeout, keeping
# the input in $(FUZZ_BUILD)/artifacts. `make test` runs it for 60 s.
$(STAMPS)/fuzz-system: scripts/setup-system.sh
	@mkdir -p $(STAMPS)
	scripts/setup-system.sh --fuzz
	@touch $@

# Every firmware source (the board logic, no OS calls) is instrumented; libFuzzer's main links in.
FUZZ_SOURCES := firmware_sim/fuzz/parser_fuzzer.cpp $(wildcard firmware_sim/src/*.cpp)
FUZZ_OBJECTS := $(patsubst %.cpp,$(FUZZ_BUILD)/%.o,$(FUZZ_SOURCES))
FUZZ_SANITIZE := -fsanitize=address,undefined -fno-sanitize-recover=undefined
$(FUZZ_BUILD)/%.o: %.cpp $(STAMPS)/fuzz-system $(wildcard firmware_sim/include/gritsbot_sim/*.hpp)
	@mkdir -p $(dir $@)
	clang++-14 -std=c++17 -O1 -g -fno-omit-frame-pointer $(FUZZ_SANITIZE) \
	  -fsanitize=fuzzer-no-link -Ifirmware_sim/include -c $< -o $@

$(FUZZER): $(FUZZ_OBJECTS)
	clang++-14 $(FUZZ_SANITIZE) -fsanitize=fuzzer $^ -o $@

fuzz: $(FUZZER)
	@mkdir -p $(FUZZ_BUILD)/corpus $(FUZZ_BUILD)/artifacts
	$(FUZZER) -max_total_time=$(FUZZ_SECONDS) -timeout=30 -rss_limit_mb=2048 -max_len=8192 \
	  -dict=firmware_sim/fuzz/parser.dict -artifact_prefix=$(FUZZ_BUILD)/artifacts/ \
	  -print_final_stats=1 $(FUZZ_BUILD)/corpus firmware_sim/fuzz/corpus

test-fuzz: fuzz

# Regenerates the committed seed corpus from the protocol's byte vectors.
fuzz-corpus:
	$(PYTHON) firmware_sim/fuzz/make_corpus.py tests/data/protocol_vectors.json firmware_sim/fuzz/corpus

lint: $(STAMPS)/install
	$(VENV)/bin/ruff check python tests/python bench
	$(VENV)/bin/ruff format --check python tests/python bench
	$(VENV)/bin/mypy
	$(VENV)/bin/clang-format --dry-run -Werror $$(git ls-files '*.cpp' '*.hpp')

stubs: $(STAMPS)/install
	$(PY) scripts/generate_stubs.py python/nidmpc/_core.pyi

bench: $(STAMPS)/install
	$(PY) -m pip install -q ".[bench]" --no-build-isolation
	$(PY) bench/run.py

clean:
	rm -rf build $(VENV) $(OUT)
