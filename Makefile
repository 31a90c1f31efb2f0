# subsfm - plain GNU Makefile. Honours CC, AR, CFLAGS, LDFLAGS, PKG_CONFIG, CROSS,
# PREFIX, LIBDIR, DESTDIR.
#
# Cross builds: CROSS=aarch64-linux-gnu- sets CC, AR and PKG_CONFIG to the
# prefixed tools (each may still be given on its own); PKG_CONFIG must answer
# for the target (its .pc files, no host directories): see docs/port.md and
# scripts/check-targets.sh, which builds and runs the suites on i386, armhf, arm64.
#
#   make            static and shared library in build/
#   make test       install what is missing, build, run the Check and pytest suites
#   make demo       run the main example
#   make bench      accuracy and speed benchmarks (bench/)
#   make check-asan C suites under AddressSanitizer and UBSan
#   make check-tsan the thread test under ThreadSanitizer
#   make check-targets  library and C suites built for i386, armhf, arm64 and run
#   make check-stack    stack usage, recursion and writable statics of src/
#   make check-determinism  the same solves under 1 and 2 BLAS threads: same bits
#   make install / uninstall   (PYTHON=python3: also pip-installs bindings/python)

CROSS   ?=
ifneq ($(CROSS),)
ifeq ($(origin CC),default)
CC      := $(CROSS)gcc
endif
ifeq ($(origin AR),default)
AR      := $(CROSS)ar
endif
PKG_CONFIG ?= $(CROSS)pkg-config
endif
CC      ?= cc
AR      ?= ar
PKG_CONFIG ?= pkg-config
CFLAGS  ?= -O2 -g
LDFLAGS ?=
PREFIX  ?= /usr/local
LIBDIR  ?= $(PREFIX)/lib
INCLUDEDIR ?= $(PREFIX)/include
PKGCONFIGDIR ?= $(LIBDIR)/pkgconfig
DESTDIR ?=
PYTHON  ?=
BUILD   ?= build

# The version lives only in include/subsfm.h.
version_field = $(shell sed -n 's/^\#define SUBSFM_VERSION_$(1) *\([0-9][0-9]*\).*/\1/p' include/subsfm.h)
MAJOR := $(call version_field,MAJOR)
MINOR := $(call version_field,MINOR)
PATCH := $(call version_field,PATCH)
VERSION := $(MAJOR).$(MINOR).$(PATCH)

PKG_LIBS := lapacke blas
DEPS_CFLAGS := $(shell $(PKG_CONFIG) --cflags $(PKG_LIBS) 2>/dev/null)
DEPS_LIBS := $(shell $(PKG_CONFIG) --libs $(PKG_LIBS) 2>/dev/null) -lm
CHECK_CFLAGS := $(shell $(PKG_CONFIG) --cflags check 2>/dev/null)
CHECK_LIBS := $(shell $(PKG_CONFIG) --libs check 2>/dev/null)

WARN := -std=c99 -Wall -Wextra -Wpedantic -Wshadow -Wvla -Werror
LIB_CFLAGS := $(WARN) -fPIC -fvisibility=hidden -DSUBSFM_BUILDING_LIBRARY -Iinclude -Isrc $(DEPS_CFLAGS)
TEST_CFLAGS := $(WARN) -Iinclude -Isrc -Itests/c $(DEPS_CFLAGS) $(CHECK_CFLAGS)

SRCS := $(sort $(wildcard src/*/*.c))
OBJS := $(patsubst src/%.c,$(BUILD)/obj/%.o,$(SRCS))
HDRS := include/subsfm.h $(wildcard src/*/*.h)
STATIC := $(BUILD)/libsubsfm.a
SONAME := libsubsfm.so.$(MAJOR)
SHARED := $(BUILD)/libsubsfm.so.$(VERSION)
CDEF := bindings/python/subsfm/_cdef.h

TEST_SRCS := $(sort $(wildcard tests/c/test_*.c))
TEST_BINS := $(patsubst tests/c/%.c,$(BUILD)/tests/%,$(TEST_SRCS))
EXAMPLE_SRCS := $(sort $(wildcard examples/*.c))
EXAMPLE_BINS := $(patsubst examples/%.c,$(BUILD)/examples/%,$(EXAMPLE_SRCS))
BENCH_SRCS := $(sort $(wildcard bench/*.c))
BENCH_BINS := $(patsubst bench/%.c,$(BUILD)/bench/%,$(BENCH_SRCS))

VENV := .venv
PY := $(VENV)/bin/python
# Small matrices: a threaded OpenBLAS is 10-200x slower (DESIGN.md).
RUNENV := OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1

.PHONY: all lib deps venv test test-c test-python check-symbols check-install check-python-install demo bench \
        check-asan check-abi check-cross check-fuzz check-targets target-bins test-firmware check-stack check-tsan check-determinism examples install uninstall clean

all: lib

lib: $(STATIC) $(BUILD)/libsubsfm.so $(CDEF)

deps:
	@sh scripts/ensure-deps.sh

venv: deps
	@sh scripts/ensure-venv.sh $(VENV) bindings/python/requirements.txt

$(BUILD)/obj/%.o: src/%.c $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(LIB_CFLAGS) $(CFLAGS) -c $< -o $@

$(STATIC): $(OBJS)
	@mkdir -p $(dir $@)
	rm -f $@
	$(AR) rcs $@ $(OBJS)

$(SHARED): $(OBJS) src/subsfm.map
	$(CC) -shared -Wl,-soname,$(SONAME) -Wl,--version-script=src/subsfm.map -Wl,-z,defs \
	  $(CFLAGS) $(LDFLAGS) -o $@ $(OBJS) $(DEPS_LIBS)

$(BUILD)/libsubsfm.so: $(SHARED)
	ln -sf libsubsfm.so.$(VERSION) $(BUILD)/$(SONAME)
	ln -sf $(SONAME) $@

$(CDEF): include/subsfm.h scripts/header_to_cdef.sh
	sh scripts/header_to_cdef.sh include/subsfm.h > $@.tmp && mv $@.tmp $@

$(BUILD)/tests/%: tests/c/%.c $(wildcard tests/c/*.h) $(STATIC)
	@mkdir -p $(dir $@)
	$(CC) $(TEST_CFLAGS) $(CFLAGS) $< -o $@ $(STATIC) $(CHECK_LIBS) $(DEPS_LIBS) $(LDFLAGS)

$(BUILD)/examples/%: examples/%.c $(STATIC)
	@mkdir -p $(dir $@)
	$(CC) $(WARN) -Iinclude $(CFLAGS) $< -o $@ $(STATIC) $(DEPS_LIBS) $(LDFLAGS)

$(BUILD)/bench/%: bench/%.c $(wildcard bench/*.h) $(STATIC)
	@mkdir -p $(dir $@)
	$(CC) $(WARN) -Iinclude -Isrc $(CFLAGS) $< -o $@ $(STATIC) $(DEPS_LIBS) $(LDFLAGS)

examples: $(EXAMPLE_BINS)

test: venv
	@$(MAKE) --no-print-directory lib
	@$(MAKE) --no-print-directory test-c test-firmware check-determinism check-symbols check-install
	@$(MAKE) --no-print-directory test-python

test-c: $(TEST_BINS)
	@fail=0; for t in $(TEST_BINS); do echo "== $$t"; $(RUNENV) CK_DEFAULT_TIMEOUT=120 $$t || fail=1; done; \
	  if [ $$fail -ne 0 ]; then echo "C tests FAILED"; exit 1; fi

# The firmware-style examples (static workspaces sized by the header's bounds).
test-firmware: $(filter $(BUILD)/examples/firmware%,$(EXAMPLE_BINS))
	@for e in $^; do echo "== $$e"; $(RUNENV) $$e || exit 1; done

# -rs: the summary lists every skipped test with its reason.
test-python: lib examples
	$(RUNENV) SUBSFM_LIBRARY=$(CURDIR)/$(BUILD)/$(SONAME) PYTHONPATH=bindings/python \
	  $(PY) -m pytest -q -rs tests/python

# Output bits independent of the BLAS thread count (include/subsfm.h, Determinism).
$(BUILD)/tests/solve_digest: tests/determinism/solve_digest.c $(STATIC)
	@mkdir -p $(dir $@)
	$(CC) $(WARN) -Iinclude $(CFLAGS) $< -o $@ $(STATIC) $(DEPS_LIBS) $(LDFLAGS)

check-determinism: $(BUILD)/tests/solve_digest
	@sh tests/determinism/run.sh $(BUILD)/tests/solve_digest $(BUILD)/determinism

check-symbols: lib
	@sh tests/check_symbols.sh $(STATIC) $(SHARED)

check-install: lib
	@sh tests/check_install.sh "$(MAKE)" "$(CC)"

# pip install ./bindings/python into a fresh venv outside the checkout, then a
# solve and the command-line tool on tests/fixtures (CI runs it).
check-python-install: lib
	@sh scripts/check-python-install.sh

# The C demo needs the library and the example only (no Python environment).
demo: deps
	@$(MAKE) --no-print-directory $(BUILD)/examples/demo
	$(RUNENV) $(BUILD)/examples/demo

bench: venv
	@$(MAKE) --no-print-directory lib $(BENCH_BINS)
	@sh bench/run.sh $(BUILD)

check-asan: deps
	@$(MAKE) --no-print-directory BUILD=build-asan \
	  CFLAGS="-O1 -g -DSUBSFM_ASAN -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer" \
	  LDFLAGS="-fsanitize=address,undefined" test-c

# tests/c/test_threads.c (4 threads, different solvers at once, bits equal to
# serial) with the library and the test under ThreadSanitizer; any report fails.
check-tsan: deps
	@$(MAKE) --no-print-directory BUILD=build-tsan CFLAGS="-O1 -g -fsanitize=thread" \
	  LDFLAGS="-fsanitize=thread" build-tsan/tests/test_threads
	$(RUNENV) TSAN_OPTIONS="halt_on_error=1 exitcode=66" CK_DEFAULT_TIMEOUT=1800 build-tsan/tests/test_threads

# libFuzzer over the public solvers (tests/fuzz/), with ASan and UBSan.
FUZZ_SECONDS ?= 60
check-fuzz: deps
	@sh scripts/check-fuzz.sh $(FUZZ_SECONDS)

# The library, the Check suites and the firmware examples built for i386,
# armhf and arm64 and run there (natively, qemu-arm, qemu-aarch64);
# TARGETS="arm64" for one. Installs what it needs (scripts/check-targets.sh).
TARGETS ?= i386 armhf arm64
check-targets:
	@sh scripts/check-targets.sh $(TARGETS)

# What check-targets builds for one target (with CROSS= and PKG_CONFIG=).
target-bins: lib $(TEST_BINS) $(filter $(BUILD)/examples/firmware%,$(EXAMPLE_BINS))

# Stack and statics of src/ at -O2 (scripts/check-stack.py): frames of static
# size, no recursion, the deepest chain and largest frame within these bounds
# (bytes of the library's own frames; README "Firmware"), no .data/.bss.
STACK_CHAIN_MAX ?= 16384
STACK_FRAME_MAX ?= 11264
check-stack:
	@$(MAKE) --no-print-directory BUILD=build-stack CFLAGS="-O2 -g -fstack-usage -fcallgraph-info=su" \
	  build-stack/libsubsfm.a
	@python3 scripts/check-stack.py build-stack/obj $(STACK_CHAIN_MAX) $(STACK_FRAME_MAX) \
	  --report build-stack/stack-usage.txt
	@echo "check-stack: every function's frame: build-stack/stack-usage.txt"

# src/ compiled for a Cortex-M7 (compile only: firmware links its own LAPACK).
check-cross:
	@sh scripts/check-cross.sh

# The shared library of a -g build compared with the committed ABI baseline.
check-abi: deps
	@$(MAKE) --no-print-directory BUILD=build-abi CFLAGS="-O2 -g" lib
	@sh scripts/check-abi.sh build-abi/libsubsfm.so.$(VERSION)

install: lib
	install -d $(DESTDIR)$(INCLUDEDIR) $(DESTDIR)$(LIBDIR) $(DESTDIR)$(PKGCONFIGDIR)
	install -m 644 include/subsfm.h $(DESTDIR)$(INCLUDEDIR)/subsfm.h
	install -m 644 $(STATIC) $(DESTDIR)$(LIBDIR)/libsubsfm.a
	install -m 755 $(SHARED) $(DESTDIR)$(LIBDIR)/libsubsfm.so.$(VERSION)
	ln -sf libsubsfm.so.$(VERSION) $(DESTDIR)$(LIBDIR)/$(SONAME)
	ln -sf $(SONAME) $(DESTDIR)$(LIBDIR)/libsubsfm.so
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@LIBDIR@|$(LIBDIR)|g' -e 's|@INCLUDEDIR@|$(INCLUDEDIR)|g' \
	    -e 's|@VERSION@|$(VERSION)|g' -e 's|@LIBS_PRIVATE@|$(strip $(DEPS_LIBS))|g' subsfm.pc.in \
	    > $(DESTDIR)$(PKGCONFIGDIR)/subsfm.pc
	chmod 644 $(DESTDIR)$(PKGCONFIGDIR)/subsfm.pc
	@if [ -n "$(PYTHON)" ]; then \
	  echo "install: the Python package into $(PYTHON)"; \
	  PKG_CONFIG_PATH="$(DESTDIR)$(PKGCONFIGDIR)$${PKG_CONFIG_PATH:+:$$PKG_CONFIG_PATH}" \
	    $(PYTHON) -m pip install --disable-pip-version-check -q ./bindings/python; \
	else \
	  echo "install: C library in $(DESTDIR)$(LIBDIR). Python package: make install PYTHON=python3," \
	       "or PKG_CONFIG_PATH=$(DESTDIR)$(PKGCONFIGDIR) pip install ./bindings/python"; \
	fi

uninstall:
	rm -f $(DESTDIR)$(INCLUDEDIR)/subsfm.h $(DESTDIR)$(LIBDIR)/libsubsfm.a \
	      $(DESTDIR)$(LIBDIR)/libsubsfm.so.$(VERSION) $(DESTDIR)$(LIBDIR)/$(SONAME) \
	      $(DESTDIR)$(LIBDIR)/libsubsfm.so $(DESTDIR)$(PKGCONFIGDIR)/subsfm.pc

clean:
	rm -rf $(BUILD) build-asan build-abi build-targets build-stack build-tsan build-fuzz build-fuzz-faults $(CDEF) \
	  bindings/python/build bindings/python/subsfm.egg-info
