# Quick start: `make run` (main job) and `make test` (test suite); both set up .venv themselves.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= results

.PHONY: run test fmus compilers tools bench-setup bench clean

# Debian packages, installed when missing. The cross compilers of the FMUs' Windows and aarch64
# binaries (fmubuild/platforms.py): mingw-w64, gcc for aarch64 and its C library. What the tests
# need besides: valgrind (tests/test_fmu_valgrind.py), libtbb12 (ecospy, the ecos master of
# tests/test_cross_check.py), wine64 and qemu-user (tests/test_cross_platform.py). Where they
# cannot be installed (no root), the build leaves those platforms out and says so, and the tests
# that need them are skipped and say how to install them.
BUILD_PACKAGES := gcc-mingw-w64-x86-64 gcc-aarch64-linux-gnu libc6-dev-arm64-cross
TEST_PACKAGES := valgrind libtbb12 wine64 qemu-user
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

define install_missing
	@missing=""; for pkg in $(1); do dpkg -s $$pkg >/dev/null 2>&1 || missing="$$missing $$pkg"; done; \
	if [ -n "$$missing" ]; then \
		echo "installing$$missing from Debian"; \
		($(SUDO) apt-get update -qq && $(SUDO) DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
			--no-install-recommends $$missing) \
			|| echo "warning: could not install$$missing; what needs them is skipped"; \
	fi
endef

$(BIN)/sprayboom: pyproject.toml LICENSE
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

run: $(BIN)/sprayboom compilers
	$(BIN)/sprayboom run --out $(OUT)

test: $(BIN)/sprayboom tools
	$(BIN)/python -m pytest

compilers:
	$(call install_missing,$(BUILD_PACKAGES))

tools: compilers
	$(call install_missing,$(TEST_PACKAGES))

# the foreign masters of benchmarks/cosim_rtf.py: ecospy (PyPI, in the test extra) needs Debian's libtbb12
bench-setup: $(BIN)/sprayboom tools

bench: bench-setup
	$(BIN)/python benchmarks/cosim_rtf.py

fmus: $(BIN)/sprayboom compilers
	$(BIN)/python build_fmu.py --out $(OUT)/fmus

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
