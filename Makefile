# Thin wrapper over the CMake presets. Every target installs missing packages and builds first.
#   make demo    open the workstation window on the built-in simulator (headless demo without a display)
#   make test    build and run every test
#   make bench   build and run the benchmarks
#   make fuzz    build the libFuzzer targets with clang and run each for 10^6 inputs
#   make package build the Debian package build/hipnav_VERSION_ARCH.deb (apt install ./build/hipnav_*.deb)
#   make install install under PREFIX (default /usr/local): bin/, share/hipnav/, man pages, desktop entry
PRESET ?= default
BUILD_DIR := build
CLI := $(BUILD_DIR)/app/cli/hipnav-cli

.PHONY: all deps configure build test demo bench fuzz package install clean
all: build

deps:
	@bash scripts/install-deps.sh

configure: deps
	@cmake --preset $(PRESET) >/dev/null

build: configure
	@cmake --build --preset $(PRESET) -j 2

test: build
	@ctest --preset $(PRESET)

# With a display: the workstation window on the built-in simulator. Without one (ssh, CI): the same job headless.
demo: build
	@if [ -n "$$DISPLAY" ]; then $(BUILD_DIR)/app/hipnav/hipnav; \
	else echo "make demo: no DISPLAY, so the headless demo (the window: xvfb-run $(BUILD_DIR)/app/hipnav/hipnav, or make demo on a desktop)"; \
	  $(CLI) demo --out $(BUILD_DIR)/demo-recording; fi

bench: build
	@for b in $(BUILD_DIR)/tests/benchmarks/*_bench; do $$b --benchmark_min_time=0.2; done

package: build
	@cd $(BUILD_DIR) && cpack -G DEB -B .

PREFIX ?= /usr/local
install: build
	@cmake --install $(BUILD_DIR) --prefix $(PREFIX) --strip

fuzz: deps
	@bash scripts/fuzz.sh

clean:
	@rm -rf $(BUILD_DIR) build-fuzz build-debug
