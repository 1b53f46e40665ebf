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
# headers private to the core (src/nn/*.h), for the firmware objects
CORE_HDR := $(wildcard src/nn/*.h src/rl/*.h)

CORE_OBJ := $(CORE_SRC:%.c=$(BUILD)/obj/%.o)
SIM_OBJ  := $(SIM_SRC:%.c=$(BUILD)/obj/%.o) $(SIM_CXX:%.cpp=$(BUILD)/obj/%.o)
TOOL_OBJ := $(TOOL_SRC:%.c=$(BUILD)/obj/%.o)
# the fx learn run shared by `tinyq learn` and the training firmware (issue 11)
TOOL_OBJ += $(BUILD)/obj/tools/mcu/learn.o
TEST_UOBJ:= $(TEST_UTIL:%.c=$(BUILD)/obj/%.o)
# program objects the tests exercise directly (test_infer: the file helpers; test_net,
# test_net_fx: the golden vectors' inputs, which `tinyq bench fx` uses too)
TEST_TOOL_OBJ := $(BUILD)/obj/tools/tinyq/fileio.o $(BUILD)/obj/tools/tinyq/net_golden.o
TEST_BIN := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)

LIB      := $(BUILD)/libtinyq.a
SIMLIB   := $(BUILD)/libtinyq_sim.a
TOOL     := $(BUILD)/tinyq

.PHONY: all test asan cross install deps clean demo check-heap check-stack check-install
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
# tinyq report --target finds the firmware sources where the program was built
$(BUILD)/obj/tools/tinyq/report_mcu.o: CFLAGS += -DTQ_SOURCE_DIR='"$(CURDIR)"'
# ---- the agent's program pieces (issue 7): the config file parser is libinih; model files
# carry the Makefile's VERSION in their metadata
TOOL_LIBS := -linih
$(BUILD)/obj/tools/tinyq/model_file.o: CFLAGS = $(CFLAGS_HOST) -DTQ_VERSION_STRING='"$(VERSION)"'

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

# ---- tinyq plot: PLplot (libplplot-dev; plplot-driver-cairo at run time) -----------------
# Its header is included as a system header (it trips -Wstrict-prototypes); only cmd_plot.o
# and the program link need it. plot_data.c (the log reader) does not.
PLPLOT_CFLAGS := $(patsubst -I%,-isystem %,$(shell $(PKG_CONFIG) --cflags plplot 2>/dev/null))
PLPLOT_LIBS   := $(or $(shell $(PKG_CONFIG) --libs plplot 2>/dev/null),-lplplot)
$(BUILD)/obj/tools/tinyq/cmd_plot.o: CFLAGS += $(PLPLOT_CFLAGS)
# test_plot.c compiles the program's plot_data.c in (fileio.o is linked into every test)
$(BUILD)/obj/tests/test_plot.o: tools/tinyq/plot_data.c

# ---- fuzzing (issue 12): libFuzzer targets -------------------------------------------------
# A target is tests/fuzz/fuzz_<name>.c (it #includes the program files it tests), its seed
# corpus tests/fuzz/corpus/<name>/ and its findings tests/fuzz/regress/<name>/. `make fuzz`
# builds each with clang -fsanitize=fuzzer,address,undefined in build/fuzz/ and runs it for
# FUZZ_SECONDS (new inputs go to build/fuzz/corpus/<name>/, crashes to
# build/fuzz/artifacts/<name>/); `make test` replays every committed input through the same code
# (BUILD/tests/test_fuzz_<name>, tests/fuzz/replay.c). A new target needs no Makefile line, only
# one FUZZ_OPTS_<name> line below if it wants libFuzzer options and one FUZZ_LIBS_<name> line if
# it links a library (e.g. FUZZ_LIBS_config := -linih).
FUZZ_NAMES   := $(patsubst tests/fuzz/fuzz_%.c,%,$(wildcard tests/fuzz/fuzz_*.c))
FUZZ_SECONDS ?= 180
FUZZ_CC      ?= clang
FUZZ_DIR     := build/fuzz
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
FUZZ_OPTS_st_net  := -max_len=16384
FUZZ_OPTS_obsfile := -max_len=240000 -len_control=0
FUZZ_OPTS_checkpoint := -max_len=131072
FUZZ_OPTS_s8model := -max_len=65536
FUZZ_LIBS_checkpoint := -linih
FUZZ_LIBS_config := -linih
FUZZ_REPLAY  := $(FUZZ_NAMES:%=$(BUILD)/tests/test_fuzz_%)
TEST_BIN     += $(FUZZ_REPLAY)

$(BUILD)/obj/tests/fuzz/replay_%.o: tests/fuzz/replay.c tests/fuzz/fuzz_%.c tests/fuzz/fuzz.h \
        $(HEADERS) $(LOCAL_HDR) $(TOOL_SRC) | $(BUILD)/deps-test.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  CC      $< ($*)")
	$(Q)$(CC) $(CFLAGS_HOST) -Wno-double-promotion -DFUZZ_NAME='"$*"' -DFUZZ_FILE='"fuzz_$*.c"' \
	    -c $< -o $@
$(BUILD)/tests/test_fuzz_%: $(BUILD)/obj/tests/fuzz/replay_%.o $(LIB)
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CXX) $(SAN) -o $@ $< $(LIB) -lcmocka -lm $(FUZZ_LIBS_$*)

# ---- soak (issue 12): the replay checker of tools/soak.sh ---------------------------------
# BUILD/tools/replay_check DIR: a tinyq train run's replay against log.csv's episode
# boundaries (tools/soak/replay_check.c); tests/test_soak.c runs it on a short run.
REPLAY_CHECK := $(BUILD)/tools/replay_check
$(REPLAY_CHECK): tools/soak/replay_check.c $(BUILD)/obj/tools/tinyq/train_cfg.o $(LIB) $(HEADERS) \
        $(LOCAL_HDR)
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  LD      $@")
	$(Q)$(CC) $(CFLAGS_HOST) -o $@ $< $(BUILD)/obj/tools/tinyq/train_cfg.o $(LIB) -linih -lm
test: $(REPLAY_CHECK)

.PHONY: fuzz fuzz-build
# the core built with clang and instrumented for coverage, less the files written with GCC's
# vector extensions (clang has no __builtin_shuffle): those are built by GCC, without
# sanitizers or coverage (only the checkpoint target links them, through the agent, and runs
# none of their kernels)
FUZZ_GCC_SRC  := src/nn/conv_f32.c src/nn/dense_f32.c src/nn/gemm_f32.c src/nn/im2col_f32.c
FUZZ_CORE_SRC := $(filter-out $(FUZZ_GCC_SRC),$(CORE_SRC))
FUZZ_CORE_OBJ := $(FUZZ_CORE_SRC:%.c=$(FUZZ_DIR)/obj/%.o) $(FUZZ_GCC_SRC:%.c=$(FUZZ_DIR)/obj-gcc/%.o)
$(FUZZ_DIR)/obj-gcc/%.o: %.c $(HEADERS) $(LOCAL_HDR) | $(BUILD)/deps.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  CC      $< (fuzz, GCC)")
	$(Q)$(CC) $(CSTD) $(WARN) $(OPT) -fno-math-errno -Iinclude -c $< -o $@
$(FUZZ_DIR)/obj/%.o: %.c $(HEADERS) tests/fuzz/coverage-ignore.txt | $(BUILD)/deps-fuzz.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  FUZZ-CC $<")
	$(Q)$(FUZZ_CC) $(CSTD) $(WARN) -O2 -g -fno-math-errno -Iinclude $(FUZZ_SAN) \
	    -fsanitize=fuzzer-no-link -fsanitize-coverage-ignorelist=tests/fuzz/coverage-ignore.txt \
	    -c $< -o $@
$(FUZZ_DIR)/libtinyq_fuzz.a: $(FUZZ_CORE_OBJ)
	$(Q)rm -f $@ && ar rcs $@ $^
$(FUZZ_DIR)/fuzz_%: tests/fuzz/fuzz_%.c tests/fuzz/fuzz.h $(HEADERS) $(LOCAL_HDR) $(TOOL_SRC) \
        $(FUZZ_DIR)/libtinyq_fuzz.a
	@$(if $(Q),echo "  FUZZ-LD $@")
	$(Q)$(FUZZ_CC) $(CFLAGS_HOST) -g $(FUZZ_SAN) -fsanitize=fuzzer -o $@ $< \
	    $(FUZZ_DIR)/libtinyq_fuzz.a -lm $(FUZZ_LIBS_$*)
fuzz-build: $(FUZZ_NAMES:%=$(FUZZ_DIR)/fuzz_%)
fuzz-run-%: $(FUZZ_DIR)/fuzz_%
	@mkdir -p $(FUZZ_DIR)/corpus/$* $(FUZZ_DIR)/artifacts/$*
	$(FUZZ_DIR)/fuzz_$* -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 $(FUZZ_OPTS_$*) \
	    -artifact_prefix=$(FUZZ_DIR)/artifacts/$*/ $(FUZZ_DIR)/corpus/$* tests/fuzz/corpus/$*
# one target after the other (each for FUZZ_SECONDS), whatever -j says
fuzz: fuzz-build
	$(Q)for n in $(FUZZ_NAMES); do $(MAKE) --no-print-directory -j1 fuzz-run-$$n || exit 1; done

$(TOOL): LDLIBS += $(PLPLOT_LIBS)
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

# The Cortex-M4 build's stack frames (gcc -fstack-usage): none over CORE_STACK_MAX bytes, so a
# host-only fast path cannot silently enlarge a frame the firmware runs (the gathered
# convolutions' offset tables once did: 32 KiB). Allowed, host-side only: the GPTQ
# calibration's patch buffers (hess_observe, quant.c: 41 KiB; `tinyq export` on the host).
CORE_STACK_MAX ?= 2560
CORE_STACK_ALLOWED := hess_observe
check-stack: $(BUILD)/cortex-m4/libtinyq.a
	@# objects compiled before -fstack-usage have no report: build them again
	@for f in $(M4_OBJ:.o=.su); do [ -f $$f ] || { rm -f $(M4_OBJ) $<; \
	    $(MAKE) --no-print-directory $<; break; }; done
	@bad=$$(cat $(M4_OBJ:.o=.su) | awk -F'\t' -v max=$(CORE_STACK_MAX) \
	    '{ n = split($$1, f, ":"); if ($$2 + 0 > max && f[n] !~ /^($(CORE_STACK_ALLOWED))$$/) print }'); \
	if [ -n "$$bad" ]; then echo "$$bad"; \
	    echo "error: Cortex-M4 stack frames over $(CORE_STACK_MAX) bytes (above)"; exit 1; fi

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

test: $(BUILD)/deps-test.stamp all check-heap check-stack check-install mcu-check $(BUILD)/cortex-m0/libtinyq_int.a $(TEST_BIN) $(PORTABLE_GEMM_TEST)
	@bash tests/run.sh $(BUILD)

asan:
	$(MAKE) BUILD=build/asan SAN="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined" test

# ---- valgrind (issue 12): the whole suite under memcheck, the tinyq runs of the tests included
# (tests/valgrind.sh; suppressions in tests/valgrind.supp: leaks inside PLplot, fontconfig, Mesa),
# then a short training run of its own (valgrind-train: 3 episodes with learning, then a resume
# to a 4th, the FMA kernels included); any memory error or definite leak fails. The suite runs
# as valgrind-suite does (its smaller modes, TQ_ISA=generic for the three training-heavy
# programs), at normal priority.
.PHONY: valgrind valgrind-train
valgrind: $(BUILD)/deps-test.stamp $(BUILD)/deps-valgrind.stamp all $(TEST_BIN) \
        $(PORTABLE_GEMM_TEST) $(REPLAY_CHECK)
	@VG_NICE=0 bash tests/valgrind-suite.sh $(BUILD) $(BUILD)/valgrind
	@$(MAKE) --no-print-directory valgrind-train
VALGRIND_TRAIN := --replay_capacity 300 --max_episode_steps 200 --batch_size 8 --action_repeat 4 \
                  --learning_starts 16 --train_freq 2 --target_sync 20 --seed 1
# the same suite one program at a time at nice 19 (only idle CPU), a log per program and a
# summary in $(BUILD)/valgrind/ (tests/valgrind-suite.sh: smaller modes for the heavy programs)
.PHONY: valgrind-suite
valgrind-suite: $(BUILD)/deps-test.stamp $(BUILD)/deps-valgrind.stamp all $(TEST_BIN) \
        $(PORTABLE_GEMM_TEST) $(REPLAY_CHECK)
	@bash tests/valgrind-suite.sh $(BUILD) $(BUILD)/valgrind
valgrind-train: $(BUILD)/deps-valgrind.stamp all
	@rm -rf $(BUILD)/valgrind-train
	tests/valgrind.sh $(TOOL) train --episodes 3 --out $(BUILD)/valgrind-train $(VALGRIND_TRAIN) >/dev/null
	tests/valgrind.sh $(TOOL) train --resume $(BUILD)/valgrind-train --episodes 4 >/dev/null
	@echo "valgrind-train: 3 episodes + a resume to 4 under memcheck: no error, no definite leak"

# ---- Cortex-M4F cross build of the portable core -------------------------------------------
ARM_CC     ?= arm-none-eabi-gcc
ARM_AR     ?= arm-none-eabi-ar
M4_FLAGS   := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
ARM_CFLAGS := $(CSTD) $(WARN) -O2 -ffp-contract=off -ffunction-sections -fdata-sections -Iinclude
M4_OBJ     := $(CORE_SRC:%.c=$(BUILD)/cortex-m4/obj/%.o)

$(BUILD)/cortex-m4/obj/%.o: %.c $(HEADERS) $(LOCAL_HDR) | $(BUILD)/deps-cross.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  ARM-CC  $<")
	$(Q)$(ARM_CC) $(M4_FLAGS) $(ARM_CFLAGS) -fstack-usage -c $< -o $@

$(BUILD)/cortex-m4/libtinyq.a: $(M4_OBJ)
	rm -f $@ && $(ARM_AR) rcs $@ $^

# ---- Cortex-M0 (no FPU) and 32-bit RISC-V builds (issue 10) --------------------------------
# Cortex-M0: the integer-only files (every *_s8.c and *_fx.c) in build/cortex-m0/libtinyq_int.a;
# the build fails if they reference a soft-float helper (__aeabi_f*, __aeabi_d*, __aeabi_*2f,
# __aeabi_*2d, __addsf3 and the other libgcc float routines). RISC-V rv32imc with picolibc:
# the whole core in build/rv32imc/libtinyq.a (floats in software there, which is allowed).
INT_SRC    := $(sort $(wildcard src/nn/*_s8.c src/nn/*_fx.c src/rl/*_fx.c))
M0_FLAGS   := -mcpu=cortex-m0 -mthumb -mfloat-abi=soft
M0_OBJ     := $(INT_SRC:%.c=$(BUILD)/cortex-m0/obj/%.o)
RV_CC      ?= riscv64-unknown-elf-gcc
RV_AR      ?= riscv64-unknown-elf-ar
RV_FLAGS   := -march=rv32imc -mabi=ilp32 --specs=picolibc.specs
RV_OBJ     := $(CORE_SRC:%.c=$(BUILD)/rv32imc/obj/%.o)
SOFTFLOAT_RE := __aeabi_([fd]|[a-z0-9]+2[fd]$$)|__[a-z]*(sf|df)[a-z0-9]*$$

$(BUILD)/cortex-m0/obj/%.o: %.c $(HEADERS) $(LOCAL_HDR) | $(BUILD)/deps-cross.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  M0-CC   $<")
	$(Q)$(ARM_CC) $(M0_FLAGS) $(ARM_CFLAGS) -c $< -o $@
$(BUILD)/cortex-m0/libtinyq_int.a: $(M0_OBJ)
	$(Q)rm -f $@ && $(ARM_AR) rcs $@ $^
	$(Q)if arm-none-eabi-nm -u $@ | awk '{print $$NF}' | grep -E '$(SOFTFLOAT_RE)'; then \
	    echo "error: the integer-only core ($(INT_SRC)) references soft-float helpers on Cortex-M0"; \
	    rm -f $@; exit 1; fi
$(BUILD)/rv32imc/obj/%.o: %.c $(HEADERS) $(LOCAL_HDR) | $(BUILD)/deps-cross.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  RV-CC   $<")
	$(Q)$(RV_CC) $(RV_FLAGS) $(ARM_CFLAGS) -c $< -o $@
$(BUILD)/rv32imc/libtinyq.a: $(RV_OBJ)
	$(Q)rm -f $@ && $(RV_AR) rcs $@ $^

cross: $(BUILD)/cortex-m4/libtinyq.a $(BUILD)/cortex-m0/libtinyq_int.a $(BUILD)/rv32imc/libtinyq.a

# ---- firmware demo under QEMU (tools/mcu/, issue 10) -----------------------------------------
# make mcu: build/mcu/demo-m4.elf (int8) and demo-m4-f32.elf (float32) from an exported model and
# recorded observation stacks; make mcu-check (run by make test): both under qemu-system-arm,
# output bit for bit against the host's tinyq infer, and the int8 demo's flash/RAM budgets.
# MCU_MODEL: the trained model when it exists, else a Xavier-initialised network (seed 1).
MCU        := $(BUILD)/mcu
MCU_MODEL  ?= $(if $(wildcard tools/models/carracing-dqn.safetensors),tools/models/carracing-dqn.safetensors,)
MCU_NOBS   := 8
QEMU_ARM   ?= qemu-system-arm
ARM_SIZE   ?= arm-none-eabi-size
ARM_OBJDUMP ?= arm-none-eabi-objdump
MCU_CFLAGS := $(CSTD) $(WARN) -O2 -ffp-contract=off -ffunction-sections -fdata-sections -Iinclude \
              -Itools/mcu -I$(MCU) -DTQ_USER_CONFIG='"mcu_config.h"'
MCU_LDFLAGS = -nostartfiles --specs=nosys.specs -Wl,--gc-sections -T tools/mcu/mps2-an386.ld
MCU_S8_SRC := $(sort $(wildcard src/nn/*_s8.c))
MCU_CORE_OBJ := $(CORE_SRC:%.c=$(MCU)/obj/%.o)
MCU_S8_OBJ := $(MCU_S8_SRC:%.c=$(MCU)/obj/%.o)
MCU_RT_OBJ := $(MCU)/obj/startup.o $(MCU)/obj/semihost.o
MCU_QEMU    = timeout 120 $(QEMU_ARM) -M mps2-an386 -display none -monitor none -serial none -chardev stdio,id=sh0 \
              -semihosting-config enable=on,target=native,chardev=sh0
# budgets of the int8 demo: flash (model + code, the .obs test inputs excluded), static RAM
MCU_FLASH_MAX := 716800
MCU_RAM_MAX   := 40960

.PHONY: mcu mcu-check mcu-tools
mcu-tools: $(BUILD)/deps-firmware.stamp
	@command -v $(ARM_CC) >/dev/null || { echo "mcu: $(ARM_CC) not found (Debian: gcc-arm-none-eabi, libnewlib-arm-none-eabi)"; exit 1; }
	@command -v $(QEMU_ARM) >/dev/null || { echo "mcu: $(QEMU_ARM) not found (Debian: qemu-system-arm)"; exit 1; }
	@command -v $(RV_CC) >/dev/null || { echo "mcu: $(RV_CC) not found (Debian: gcc-riscv64-unknown-elf, picolibc-riscv64-unknown-elf)"; exit 1; }
	@command -v $(QEMU_RV) >/dev/null || { echo "mcu: $(QEMU_RV) not found (Debian: qemu-system-misc)"; exit 1; }

$(MCU)/obj/%.o: %.c $(HEADERS) $(CORE_HDR) $(wildcard tools/mcu/*.h) | $(BUILD)/deps-firmware.stamp
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  MCU-CC  $<")
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_CFLAGS) -c $< -o $@
$(MCU)/obj/%.o: tools/mcu/%.c tools/mcu/semihost.h
	@mkdir -p $(dir $@)
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_CFLAGS) -c $< -o $@

$(MCU)/calib.f32: $(TOOL) tests/data/conformance/seed_0/actions.txt
	@mkdir -p $(MCU)
	$(Q)$(TOOL) rollout --seed 0 --actions tests/data/conformance/seed_0/actions.txt --stacks $@ >/dev/null
$(MCU)/obs.f32: $(TOOL) tests/data/conformance/seed_1/actions.txt
	@mkdir -p $(MCU)
	$(Q)head -n $$(($(MCU_NOBS) - 1)) tests/data/conformance/seed_1/actions.txt > $(MCU)/obs_actions.txt
	$(Q)$(TOOL) rollout --seed 1 --actions $(MCU)/obs_actions.txt --stacks $@ >/dev/null
$(MCU)/model.safetensors: $(TOOL) $(MCU_MODEL)
	@mkdir -p $(MCU)
	$(Q)$(if $(MCU_MODEL),cp $(MCU_MODEL) $@,$(TOOL) export --xavier 1 --numeric f32 --format safetensors --out $@)
$(MCU)/model_s8.h: $(MCU)/model.safetensors $(MCU)/calib.f32
	$(Q)$(TOOL) export --model $< --numeric s8 --calib $(MCU)/calib.f32 --format c --target cortex-m4 --out $@
$(MCU)/model_f32.h: $(MCU)/model.safetensors
	$(Q)$(TOOL) export --model $< --numeric f32 --format c --out $@
$(MCU)/obs.h: $(MCU)/obs.f32
	$(Q)$(TOOL) export --stacks $< --out $@

$(MCU)/obj/demo_s8.o: tools/mcu/demo.c $(MCU)/model_s8.h $(MCU)/obs.h $(HEADERS)
	@mkdir -p $(dir $@)
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_CFLAGS) -DTQ_MCU_S8 -c $< -o $@
$(MCU)/obj/report_s8.o: tools/mcu/demo.c $(MCU)/model_s8.h $(MCU)/obs.h $(HEADERS)
	@mkdir -p $(dir $@)
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_CFLAGS) -DTQ_MCU_S8 -DTQ_MCU_REPORT -c $< -o $@
$(MCU)/obj/demo_f32.o: tools/mcu/demo.c $(MCU)/model_f32.h $(MCU)/obs.h $(HEADERS)
	@mkdir -p $(dir $@)
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_CFLAGS) -DTQ_MCU_F32 -c $< -o $@

$(MCU)/demo-m4.elf: $(MCU)/obj/demo_s8.o $(MCU_S8_OBJ) $(MCU_RT_OBJ)
	@$(if $(Q),echo "  MCU-LD  $@")
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_LDFLAGS) -Wl,--defsym=TQ_MCU_STACK=1024 -o $@ $^
$(MCU)/report-m4.elf: $(MCU)/obj/report_s8.o $(MCU_S8_OBJ) $(MCU_RT_OBJ)
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_LDFLAGS) -Wl,--defsym=TQ_MCU_STACK=1024 -o $@ $^
$(MCU)/demo-m4-f32.elf: $(MCU)/obj/demo_f32.o $(MCU_CORE_OBJ) $(MCU_RT_OBJ)
	@$(if $(Q),echo "  MCU-LD  $@")
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_LDFLAGS) -Wl,--defsym=TQ_MCU_STACK=16384 -o $@ $^ -lm

# the kernels' DSP paths against the same sources built portable (TQ_S8_NO_DSP, ref_ names)
MCU_REF_DEFS := -DTQ_S8_NO_DSP -Dtq_conv_forward_s8=ref_conv_forward_s8 \
    -Dtq_conv_scratch_size_s8=ref_conv_scratch_size_s8 -Dtq_dense_forward_s8=ref_dense_forward_s8 \
    -Dtq_dense_acc_s8=ref_dense_acc_s8 -Dtq_requant_s8=ref_requant_s8 -Dtq_s8_fold_bias=ref_s8_fold_bias \
    -Dtq_dense_forward16_s8=ref_dense_forward16_s8 -Dtq_dense_acc16_s8=ref_dense_acc16_s8 \
    -Dtq_conv_forward16_s8=ref_conv_forward16_s8 -Dtq_dense_forward16x16_s8=ref_dense_forward16x16_s8
MCU_REF_OBJ := $(patsubst src/nn/%.c,$(MCU)/obj/ref/%.o,$(filter-out src/nn/net_s8.c,$(MCU_S8_SRC)))
$(MCU)/obj/ref/%.o: src/nn/%.c $(HEADERS) $(CORE_HDR) | $(BUILD)/deps-firmware.stamp
	@mkdir -p $(dir $@)
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_CFLAGS) $(MCU_REF_DEFS) -c $< -o $@
$(MCU)/kernel-check-m4.elf: $(MCU)/obj/kernel_check.o $(filter-out $(MCU)/obj/src/nn/net_s8.o,$(MCU_S8_OBJ)) $(MCU_REF_OBJ) $(MCU_RT_OBJ)
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_LDFLAGS) -Wl,--defsym=TQ_MCU_STACK=4096 -o $@ $^

# the int8 demo on RISC-V (rv32imc, picolibc with semihosting) under qemu-system-riscv32
QEMU_RV    ?= qemu-system-riscv32
RV_LINK    := -Wl,--defsym=__flash=0x80000000 -Wl,--defsym=__flash_size=0x400000 \
              -Wl,--defsym=__ram=0x80400000 -Wl,--defsym=__ram_size=0x400000
MCU_RV_OBJ := $(MCU_S8_SRC:%.c=$(MCU)/rv32/%.o) $(MCU)/rv32/semihost.o
$(MCU)/rv32/%.o: %.c $(HEADERS) $(CORE_HDR) $(wildcard tools/mcu/*.h) | $(BUILD)/deps-firmware.stamp
	@mkdir -p $(dir $@)
	$(Q)$(RV_CC) $(RV_FLAGS) $(MCU_CFLAGS) -c $< -o $@
$(MCU)/rv32/semihost.o: tools/mcu/semihost.c tools/mcu/semihost.h
	@mkdir -p $(dir $@)
	$(Q)$(RV_CC) $(RV_FLAGS) $(MCU_CFLAGS) -c $< -o $@
$(MCU)/rv32/demo_s8.o: tools/mcu/demo.c $(MCU)/model_s8.h $(MCU)/obs.h $(HEADERS)
	@mkdir -p $(dir $@)
	$(Q)$(RV_CC) $(RV_FLAGS) $(MCU_CFLAGS) -DTQ_MCU_S8 -c $< -o $@
$(MCU)/demo-rv32.elf: $(MCU)/rv32/demo_s8.o $(MCU_RV_OBJ)
	@$(if $(Q),echo "  RV-LD   $@")
	$(Q)$(RV_CC) $(RV_FLAGS) --oslib=semihost --crt0=semihost $(RV_LINK) -o $@ $^

mcu: mcu-tools $(MCU)/demo-rv32.elf $(MCU)/demo-m4.elf $(MCU)/demo-m4-f32.elf $(MCU)/report-m4.elf $(MCU)/kernel-check-m4.elf

# 'mcu-check: SKIPPED ...' is never printed: a missing toolchain or QEMU fails make test
# (tools/install-deps.sh installs them), so a green suite always includes the firmware check.
mcu-check: mcu
	$(Q)$(MCU_QEMU) -kernel $(MCU)/kernel-check-m4.elf || { echo "mcu-check: kernel-check-m4.elf failed"; exit 1; }
	$(Q)$(MCU_QEMU) -kernel $(MCU)/demo-m4.elf > $(MCU)/demo-s8.out || { echo "mcu-check: demo-m4.elf failed under QEMU"; exit 1; }
	$(Q)$(TOOL) infer --model $(MCU)/model.safetensors --numeric s8 --calib $(MCU)/calib.f32 --raw --input $(MCU)/obs.f32 > $(MCU)/host-s8.out
	$(Q)cmp -s $(MCU)/demo-s8.out $(MCU)/host-s8.out || { echo "mcu-check: int8 firmware output differs from tinyq infer --numeric s8 --raw"; diff $(MCU)/demo-s8.out $(MCU)/host-s8.out | head; exit 1; }
	$(Q)timeout 120 $(QEMU_RV) -M virt -bios none -display none -monitor none -serial none -chardev stdio,id=sh0 \
	    -semihosting-config enable=on,target=native,chardev=sh0 -kernel $(MCU)/demo-rv32.elf > $(MCU)/demo-rv32.out \
	    || { echo "mcu-check: demo-rv32.elf failed under QEMU"; exit 1; }
	$(Q)cmp -s $(MCU)/demo-rv32.out $(MCU)/host-s8.out || { echo "mcu-check: RISC-V int8 output differs from the host"; exit 1; }
	$(Q)$(MCU_QEMU) -kernel $(MCU)/demo-m4-f32.elf > $(MCU)/demo-f32.out || { echo "mcu-check: demo-m4-f32.elf failed under QEMU"; exit 1; }
	$(Q)$(TOOL) infer --model $(MCU)/model.safetensors --input $(MCU)/obs.f32 > $(MCU)/host-f32.out
	$(Q)cmp -s $(MCU)/demo-f32.out $(MCU)/host-f32.out || { echo "mcu-check: float32 firmware output differs from tinyq infer --numeric f32"; diff $(MCU)/demo-f32.out $(MCU)/host-f32.out | head; exit 1; }
	$(Q)$(ARM_SIZE) -A $(MCU)/demo-m4.elf | awk -v fmax=$(MCU_FLASH_MAX) -v rmax=$(MCU_RAM_MAX) \
	    '$$1==".text"||$$1==".ARM.exidx"||$$1==".data"{f+=$$2} $$1==".data"||$$1==".bss"||$$1==".stack"{r+=$$2} \
	     END{printf "mcu-check: int8 demo flash %d bytes (budget %d), static RAM %d bytes incl. 1 KiB stack (budget %d)\n",f,fmax,r,rmax; exit !(f<=fmax && r<=rmax)}' \
	    || { echo "mcu-check: the int8 demo is over its budget"; exit 1; }
	@echo "mcu-check: int8 (Cortex-M4 DSP, RISC-V rv32imc) and float32 firmware match the host bit for bit on $(MCU_NOBS) stacks"

# ---- training firmware (issue 11): fx DQN learn steps on the Cortex-M4 -------------------------
# build/mcu/train-m4.elf runs MCU_TR_STEPS learn steps (tq_net_learn_fx: target forward, online
# forward and backward, clipping, Adam; target sync every MCU_TR_SYNC steps) of the paper's
# network at batch MCU_TR_BATCH on the last MCU_TR_N transitions of a recorded CarRacing episode
# (seed 1, tools/mcu/train-actions.txt: full gas, mixed actions, off the playfield at step 361,
# so the last transition is a termination with reward -100), linked into flash; mcu-check
# compares its output with `tinyq learn` on the same data, bit for bit, and checks that the
# image does no floating-point arithmetic (GCC may still spill integers to FPU registers:
# vmov/vldr/vpush are allowed).
MCU_TR_N     := 40
MCU_TR_STEPS := 4
MCU_TR_BATCH := 8
MCU_TR_SYNC  := 3
MCU_TR_ARGS   = --model $(MCU)/model.safetensors --stacks $(MCU)/train.f32 --trajectory $(MCU)/train.csv \
                --steps $(MCU_TR_STEPS) --batch $(MCU_TR_BATCH) --sync $(MCU_TR_SYNC) --seed 1
# the learn step keeps small arrays on the stack (the fx kernels' per-call buffers)
MCU_TR_STACK := 16384
$(MCU)/train.f32 $(MCU)/train.csv &: $(TOOL) tools/mcu/train-actions.txt
	@mkdir -p $(MCU)
	$(Q)$(TOOL) rollout --seed 1 --actions tools/mcu/train-actions.txt --stacks $(MCU)/train-episode.f32 > $(MCU)/train-episode.csv
	$(Q)tail -c $$(( ($(MCU_TR_N) + 1) * 112896 )) $(MCU)/train-episode.f32 > $(MCU)/train.f32
	$(Q){ head -n 1 $(MCU)/train-episode.csv; tail -n $(MCU_TR_N) $(MCU)/train-episode.csv; } > $(MCU)/train.csv.tmp
	$(Q)rm -f $(MCU)/train-episode.f32 && mv $(MCU)/train.csv.tmp $(MCU)/train.csv
$(MCU)/train_obs.h: $(MCU)/train.f32
	$(Q)$(TOOL) export --stacks $< --out $@
$(MCU)/train_data.h: Makefile $(TOOL) $(MCU)/model.safetensors $(MCU)/train.f32 $(MCU)/train.csv
	$(Q)$(TOOL) learn $(MCU_TR_ARGS) --header $@
$(MCU)/obj/train.o: tools/mcu/train.c tools/mcu/learn.h tools/mcu/timer.h $(MCU)/train_obs.h $(MCU)/train_data.h $(HEADERS)
	@mkdir -p $(dir $@)
	@$(if $(Q),echo "  MCU-CC  $<")
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_CFLAGS) -c $< -o $@
$(MCU)/obj/learn.o: tools/mcu/learn.h
$(MCU)/train-m4.elf: $(MCU)/obj/train.o $(MCU)/obj/learn.o $(MCU_CORE_OBJ) $(MCU_RT_OBJ)
	@$(if $(Q),echo "  MCU-LD  $@")
	$(Q)$(ARM_CC) $(M4_FLAGS) $(MCU_LDFLAGS) -Wl,--defsym=TQ_MCU_STACK=$(MCU_TR_STACK) -o $@ $^
mcu: $(MCU)/train-m4.elf
.PHONY: mcu-train-check
mcu-check: mcu-train-check
mcu-train-check: mcu
	$(Q)$(MCU_QEMU) -kernel $(MCU)/train-m4.elf > $(MCU)/train-m4.out || { echo "mcu-check: train-m4.elf failed under QEMU"; cat $(MCU)/train-m4.out; exit 1; }
	$(Q)$(TOOL) learn $(MCU_TR_ARGS) > $(MCU)/host-train.out
	$(Q)cmp -s $(MCU)/train-m4.out $(MCU)/host-train.out || { echo "mcu-check: the training firmware's weights differ from tinyq learn's"; diff $(MCU)/train-m4.out $(MCU)/host-train.out | head; exit 1; }
	$(Q)if $(ARM_OBJDUMP) -d $(MCU)/train-m4.elf | grep -E '^ +[0-9a-f]+:.*\sv(add|sub|mul|div|sqrt|cvt|fma|fms|fnm|nmul|nmla|nmls|mla|mls|neg|abs|cmp|rint|sel|maxnm|minnm)[a-z0-9.]*\s' | head -3 | grep .; then \
	    echo "mcu-check: the training firmware contains floating-point arithmetic (above)"; exit 1; fi
	@echo "mcu-check: fx training firmware ($(MCU_TR_STEPS) learn steps, batch $(MCU_TR_BATCH), target sync every $(MCU_TR_SYNC), paper's network) matches tinyq learn bit for bit, no floating-point arithmetic in the image"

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
