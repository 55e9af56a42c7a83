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
# The venv's cmake, ninja and tools first: a bare machine has no system ninja.
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: demo test test-cpp test-python lint bench setup clean stubs

# The paper's ellipse through the whole stack (emulated boards on ptys, JSON protocol, tracker),
# static l* against PMPC, then the paper's Sec. V experiment in-process.
demo: $(STAMPS)/install
	$(VENV)/bin/nidmpc run --emulate 2 --compare static,pmpc --time-scale 4 --duration 63 \
	  --output $(OUT)/run
	$(VENV)/bin/nidmpc paper --output $(OUT)/paper

test: lint test-cpp test-python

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
	$(PY) -m pip install -q --no-build-isolation ".[dev,robotarium,symbolic]"
	@touch $@

$(STAMPS)/ctest-build: $(STAMPS)/venv $(SOURCES) $(shell find tests/cpp tests/packaging -type f)
	$(VENV)/bin/cmake -S . -B $(CTEST_BUILD) -G Ninja -DNIDMPC_BUILD_TESTS=ON \
	  -DNIDMPC_BUILD_PYTHON=OFF -DCMAKE_BUILD_TYPE=Release
	$(VENV)/bin/cmake --build $(CTEST_BUILD) -j2
	@touch $@

test-cpp: $(STAMPS)/ctest-build
	$(VENV)/bin/ctest --test-dir $(CTEST_BUILD) --output-on-failure -j2 --no-tests=error

test-python: $(STAMPS)/install
	NIDMPC_REQUIRE_EMULATOR=1 MPLBACKEND=Agg $(PY) -m pytest -q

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
