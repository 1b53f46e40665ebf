# tinyq — one Makefile for the library, the simulator, the program, the tests and the cross build.
# Everything built goes to $(BUILD) (default build/). Sources are found by wildcard: add a file
# to src/nn, src/rl, src/sim, tools/tinyq or tests/ and it is built.

BUILD    ?= build
CC       ?= cc
CXX      ?= c++
PREFIX   ?= /usr/local
PKG_CONFIG ?= pkg-config

# Host code generation: x86-64-v3 (AVX2) when the build machine has AVX2, else the baseline,
# so the binaries run where they are built (override with ARCH=...). No -ffast-math and no FP
# contraction, so the f32 kernels compute the same bits on the host and on the microcontroller
# whatever the vector width.
UNAME_M  := $(shell uname -m)
ifeq ($(UNAME_M),x86_64)
ARCH     ?= $(if $(shell grep -m1 -ow avx2 /proc/cpuinfo 2>/dev/null),-march=x86-64-v3,)
endif
OPT      ?= -O3 $(ARCH) -ffp-contract=off
SAN      ?=
# quiet by default; `make V=1` prints every command
V        ?= 0
ifeq ($(V),1)
Q :=
else
Q := @
endif

WARN     := -Wall -Wextra -Wpedantic -Werror -Wshadow -Wdouble-promotion -Wvla \
            -Wmissing-prototypes -Wstrict-prototypes
CSTD     := -std=c11
# the core never reads errno (it returns tq_status), so sqrtf need not set it: this lets GCC
# vectorise the square roots of Adam's update (no change to any result)
CFLAGS_CORE := $(CSTD) $(WARN) $(OPT) $(SAN) -fno-math-errno -Iinclude
# host-side code may use POSIX (file I/O, clocks, processes)
CFLAGS_HOST := $(CSTD) $(WARN) $(OPT) $(SAN) -Iinclude -D_POSIX_C_SOURCE=200809L
CXXFLAGS_SIM := -std=c++17 -Wall -Wextra -Wpedantic -Werror -Wshadow $(OPT) $(SAN) -Iinclude

# OSMesa is dlopen()ed by the renderer, so a missing library is an error at env creation
SIM_LIBS := -lbox2d -lpng -lgif -lz -ldl
LDLIBS   := $(SIM_LIBS) -lstdc++ -lm -lpthread

CORE_SRC := $(sort $(wildcard src/nn/*.c src/rl/*.c))
SIM_SRC  := $(sort $(wildcard src/sim/*.c))
SIM_CXX  := $(sort $(wildcard src/sim/*.cpp))
TOOL_SRC := $(sort $(wildcard tools/tinyq/*.c))
TEST_SRC := $(sort $(wildcard tests/test_*.c))
TEST_UTIL:= $(sort $(wildcard tests/util/*.c))
HEADERS  := $(wildcard include/tinyq/*.h include/tinyq/sim/*.h)
# headers private to the program and the tests (host objects only)
LOCAL_HDR:= $(wildcard tools/tinyq/*.h tests/util/*.h src/nn/*.h src/rl/*.h src/sim/*.h)

CORE_OBJ := $(CORE_SRC:%.c=$(BUILD)/obj/%.o)
SIM_OBJ  := $(SIM_SRC:%.c=$(BUILD)/obj/%.o) $(SIM_CXX:%.cpp=$(BUILD)/obj/%.o)
TOOL_OBJ := $(TOOL_SRC:%.c=$(BUILD)/obj/%.o)
TEST_UOBJ:= $(TEST_UTIL:%.c=$(BUILD)/obj/%.o)
# program objects the tests exercise directly (test_infer: the file helpers)
TEST_TOOL_OBJ := $(BUILD)/obj/tools/tinyq/fileio.o
TEST_BIN := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)

LIB      := $(BUILD)/libtinyq.a
SIMLIB   := $(BUILD)/libtinyq_sim.a
TOOL     := $(BUILD)/tinyq

.PHONY: all test asan cross install deps clean demo check-heap check-install
# keep object files of test programs (make would delete them as intermediates)
.SECONDARY:
all: $(LIB) $(SIMLIB) $(TOOL)

# deps.stamp records that `tools/install-deps.sh build` ran (it installs only what is
# missing); deps-TARGET.stamp the same for another of its targets (test, cross, ...).
$(BUILD)/deps.stamp: tools/install-deps.sh
	@mkdir -p $(BUILD)
	bash tools/install-deps.sh build
	@touch $@
$(BUILD)/deps-%.stamp: tools/install-deps.sh
	@mkdir -p $(BUILD)
	bash tools/install-deps.sh $*
	@touch $@
deps: $(BUILD)/deps.stamp

$(BUILD)/obj/src/nn/%.o $(BUILD)/obj/src/rl/%.o: CFLAGS = $(CFLAGS_CORE)
$(BUILD)/obj/src/sim/%.o $(BUILD)/obj/tools/%.o: CFLAGS = $(CFLAGS_HOST)
# cmocka's float asserts trip -Wdouble-promotion inside its own macros
$(BUILD)/obj/tests/%.o: CFLAGS = $(CFLAGS_HOST) -Wno-double-promotion
# the tests need the test set (CMocka, ...), the rest of the build only the build set
$(BUILD)/obj/tests/%.o: | $(BUILD)/deps-test.stamp
# ---- the agent's program pieces (issue 7): the config file parser is libinih; model files
# carry the Makefile's VERSION in their metadata
TOOL_LIBS := -linih
$(BUILD)/obj/tools/tinyq/model_file.o: CFLAGS = $(CFLAGS_HOST) -DTQ_VERSION_STRING='"$(VERSION)"'
# bench_fx.c compiles the tests' golden inputs in (tests/util/net_golden.c)
$(BUILD)/obj/tools/tinyq/bench_fx.o: tests/util/net_golden.c

$(BUILD)/obj/%.o: %.c $(HEADERS) $(LOCAL_HDR) | $(BUILD)/deps.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  CC      $<")
	$(Q)$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/obj/%.o: %.cpp $(HEADERS) | $(BUILD)/deps.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  CXX     $<")
	$(Q)$(CXX) $(CXXFLAGS_SIM) -c $< -o $@

$(LIB): $(CORE_OBJ)
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  AR      $@")
	$(Q)rm -f $@ && ar rcs $@ $^

$(SIMLIB): $(SIM_OBJ)
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  AR      $@")
	$(Q)rm -f $@ && ar rcs $@ $^

$(TOOL): $(TOOL_OBJ) $(SIMLIB) $(LIB)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CXX) $(SAN) -o $@ $(TOOL_OBJ) $(SIMLIB) $(LIB) $(TOOL_LIBS) $(LDLIBS)

$(BUILD)/tests/%: $(BUILD)/obj/tests/%.o $(TEST_UOBJ) $(TEST_TOOL_OBJ) $(SIMLIB) $(LIB)
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CXX) $(SAN) -o $@ $< $(TEST_UOBJ) $(TEST_TOOL_OBJ) $(SIMLIB) $(LIB) -lcmocka $(LDLIBS)

# The main job (README): a drive with pictures, the memory map, the benchmarks -> out/
demo: all
	bash tools/install-deps.sh demo
	BUILD=$(BUILD) bash tools/demo.sh

# The core must not touch the heap, print, do file I/O, exit or keep mutable global state
# (DESIGN.md, rules of the core).
# (TQ_ASSERT's default, assert(), is the one allowed way out: it is overridable.)
CORE_BANNED := malloc|calloc|realloc|free|aligned_alloc|posix_memalign|exit|_Exit|_exit|abort|\
               printf|fprintf|vfprintf|puts|putchar|fputs|fputc|fwrite|fopen|fclose|fread|perror|\
               stdout|stderr|getenv
check-heap: $(LIB)
	@if nm -u $(LIB) | grep -wE '$(CORE_BANNED)'; then \
	    echo "error: $(LIB) references the heap, stdio or exit"; exit 1; fi
	@# no mutable global or static state: no object in .data/.bss (const tables with pointers
	@# sit in .data.rel.ro)
	@if objdump -t $(LIB) | grep -E ' O (\.t?data|\.t?bss|\*COM\*)' | grep -v '\.data\.rel\.ro'; then \
	    echo "error: $(LIB) has mutable global or static data"; exit 1; fi

# A user program built against a staged `make install` through pkg-config.
STAGE := $(abspath $(BUILD))/stage
check-install: $(LIB) $(SIMLIB) $(TOOL)
	$(Q)rm -rf $(STAGE)
	$(Q)$(MAKE) --no-print-directory BUILD=$(BUILD) PREFIX=$(STAGE) install >/dev/null
	$(Q)$(CC) $(CSTD) $(WARN) $(SAN) -Wno-double-promotion -o $(BUILD)/use_tinyq tests/install/use_tinyq.c \
	    $$(PKG_CONFIG_PATH=$(STAGE)/lib/pkgconfig $(PKG_CONFIG) --cflags --libs tinyq)
	$(Q)$(BUILD)/use_tinyq

# ---- the plain-C GEMM kernels (TQ_GEMM_PORTABLE: what a compiler without GCC's vector
# extensions builds; every other build takes the vector path): the GEMM tests run on them too
PORTABLE_GEMM_TEST := $(BUILD)/tests/test_gemm_portable
$(BUILD)/obj/portable/gemm_f32.o: src/nn/gemm_f32.c $(HEADERS) $(LOCAL_HDR) | $(BUILD)/deps.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  CC      $< (TQ_GEMM_PORTABLE)")
	$(Q)$(CC) $(CFLAGS_CORE) -DTQ_GEMM_PORTABLE -c $< -o $@
# the object comes before the library, so the library's gemm_f32.o is not linked
$(PORTABLE_GEMM_TEST): $(BUILD)/obj/tests/test_gemm.o $(BUILD)/obj/portable/gemm_f32.o $(TEST_UOBJ) $(LIB)
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CXX) $(SAN) -o $@ $< $(BUILD)/obj/portable/gemm_f32.o $(TEST_UOBJ) $(LIB) -lcmocka $(LDLIBS)

# test_threads tests the program's thread pool: it links that object
$(BUILD)/tests/test_threads: $(BUILD)/obj/tests/test_threads.o $(BUILD)/obj/tools/tinyq/threads.o $(TEST_UOBJ) $(SIMLIB) $(LIB)
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CXX) $(SAN) -o $@ $< $(BUILD)/obj/tools/tinyq/threads.o $(TEST_UOBJ) $(SIMLIB) $(LIB) -lcmocka $(LDLIBS)

test: $(BUILD)/deps-test.stamp all check-heap check-install $(TEST_BIN) $(PORTABLE_GEMM_TEST)
	@bash tests/run.sh $(BUILD)

asan:
	$(MAKE) BUILD=build/asan SAN="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined" test

# ---- Cortex-M4F cross build of the portable core -------------------------------------------
ARM_CC     ?= arm-none-eabi-gcc
ARM_AR     ?= arm-none-eabi-ar
M4_FLAGS   := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
ARM_CFLAGS := $(CSTD) $(WARN) -O2 -ffp-contract=off -ffunction-sections -fdata-sections -Iinclude
M4_OBJ     := $(CORE_SRC:%.c=$(BUILD)/cortex-m4/obj/%.o)

$(BUILD)/cortex-m4/obj/%.o: %.c $(HEADERS) $(LOCAL_HDR) | $(BUILD)/deps-cross.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  ARM-CC  $<")
	$(Q)$(ARM_CC) $(M4_FLAGS) $(ARM_CFLAGS) -c $< -o $@

$(BUILD)/cortex-m4/libtinyq.a: $(M4_OBJ)
	rm -f $@ && $(ARM_AR) rcs $@ $^

cross: $(BUILD)/cortex-m4/libtinyq.a

# ---- install ---------------------------------------------------------------------------------
VERSION := 0.1.0
install: $(LIB) $(SIMLIB) $(TOOL)
	install -d $(DESTDIR)$(PREFIX)/lib $(DESTDIR)$(PREFIX)/include/tinyq/sim \
	    $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/lib/pkgconfig
	install -m 644 $(LIB) $(SIMLIB) $(DESTDIR)$(PREFIX)/lib/
	install -m 644 include/tinyq/*.h $(DESTDIR)$(PREFIX)/include/tinyq/
	install -m 644 include/tinyq/sim/*.h $(DESTDIR)$(PREFIX)/include/tinyq/sim/
	install -m 755 $(TOOL) $(DESTDIR)$(PREFIX)/bin/
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|$(VERSION)|g' tools/tinyq.pc.in \
	    > $(DESTDIR)$(PREFIX)/lib/pkgconfig/tinyq.pc
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|$(VERSION)|g' tools/tinyq-sim.pc.in \
	    > $(DESTDIR)$(PREFIX)/lib/pkgconfig/tinyq-sim.pc

clean:
	rm -rf $(BUILD)
