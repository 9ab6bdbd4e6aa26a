# Builds build/sedsim with mpicc. `make -C engine` from the root Makefile.
CC = mpicc
PKGS = hdf5 libcjson
CFLAGS ?= -O3 -g
# The force loop is written for vector units. By default on x86-64 the engine is built for any
# CPU from x86-64-v2 up, with the advance (integrate.c) and the collisions' kernels
# (neighbours.c, collide.c) built again for x86-64-v3 (AVX2, FMA) and x86-64-v4 (AVX-512) and
# picked at start (kernels.h, collision_kernels.h). ARCH=... builds one target only
# (ARCH=-march=native: this CPU's; ARCH=-march=x86-64-v3: an AVX2 binary).
ifeq ($(origin ARCH),undefined)
  ifeq ($(shell uname -m),x86_64)
    ARCH = -march=x86-64-v2
    KERNEL_VARIANTS = v3 v4
  else
    ARCH = -march=native
  endif
endif
KERNEL_FLAGS_v3 = -march=x86-64-v3
KERNEL_FLAGS_v4 = -march=x86-64-v4 -mprefer-vector-width=512
# -g without var-tracking-assignments: the same instructions and line tables, cheaper variable
# locations in optimised code (integrate.c's many inlined kernels compile in two thirds the time)
DEBUG_FLAGS = -fno-var-tracking-assignments
CFLAGS += $(ARCH) $(DEBUG_FLAGS) -fno-math-errno -fno-trapping-math -fopenmp-simd -std=c11 -D_GNU_SOURCE -Wall -Wextra -Wno-unused-parameter -Werror=implicit-function-declaration \
          $(shell pkg-config --cflags $(PKGS))
LDLIBS = $(shell pkg-config --libs $(PKGS)) -lm
SRC = $(wildcard src/*.c)
KERNEL_SOURCES = integrate neighbours collide
OBJ = $(SRC:src/%.c=build/obj/%.o) \
      $(foreach s,$(KERNEL_SOURCES),$(KERNEL_VARIANTS:%=build/obj/$(s)_%.o))
KERNEL_DEFINES = $(foreach v,$(KERNEL_VARIANTS),-DSEDSIM_KERNEL_$(shell echo $(v) | tr a-z A-Z))

# linked under a temporary name and moved into place, so that runs in flight keep their binary
build/sedsim: $(OBJ)
	$(CC) $(CFLAGS) -o $@.tmp $(OBJ) $(LDLIBS)
	mv -f $@.tmp $@

# the engine and what the tests run (`make build`), the longest compiles (integrate.c's kernels,
# under the sanitizer too) started first, so that -j keeps every core busy to the end (each
# rule makes its own folder: an order-only folder target would let make start others first)
LONGEST = build/sanitize/obj/integrate.o $(KERNEL_VARIANTS:%=build/obj/integrate_%.o) \
          build/obj/integrate.o
all: $(LONGEST) build/sedsim tests

# unit checks of single kernels (run by tests/engine/test_kernels.py)
build/test_fastmath: tests/test_fastmath.c src/fastmath.h src/fastmath_table.h src/fastmath_table.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ tests/test_fastmath.c src/fastmath_table.c -lm

# what one grain costs in each kernel (run by bench/scaling.py); its own loops are built for this
# CPU when the engine dispatches, as the engine's advance is
BENCH_ARCH = $(if $(KERNEL_VARIANTS),-march=native,)
build/bench_kernels: tests/bench_kernels.c $(filter-out build/obj/sedsim.o,$(OBJ)) $(wildcard src/*.h)
	$(CC) $(CFLAGS) $(BENCH_ARCH) -o $@ tests/bench_kernels.c $(filter-out build/obj/sedsim.o,$(OBJ)) $(LDLIBS)

# the force loop as vector code against one grain at a time (run by tests/engine/test_kernels.py)
build/test_force_loop: tests/test_force_loop.c src/fastmath_table.c $(wildcard src/*.h)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ tests/test_force_loop.c src/fastmath_table.c -lm

tests: build/test_fastmath build/test_force_loop build/bench_kernels build/sanitize/sedsim

# fastmath.h against SLEEF and libmvec on AVX2 (bench/results/vector_math.md; needs libsleef-dev)
build/vector_math: tools/vector_math.c src/fastmath.h src/fastmath_table.h src/fastmath_table.c
	$(CC) $(filter-out -march=%,$(CFLAGS)) -march=x86-64-v3 $(shell pkg-config --cflags sleef) \
	    -o $@ tools/vector_math.c src/fastmath_table.c $(shell pkg-config --libs sleef) -lmvec -lm

# aarch64: the kernels that need no library but libm, cross-compiled and linked statically, so
# that they run under qemu-aarch64 (tests/engine/test_kernels.py), for NEON (build/aarch64) and
# for SVE (build/aarch64-sve: vector-length-agnostic code, what -march=native gives on a CPU
# with SVE); the compiler's report of the loops it made into vector code goes beside them (.vec)
AARCH64_CC = aarch64-linux-gnu-gcc
AARCH64_FLAGS = -O3 -fno-math-errno -fno-trapping-math -fopenmp-simd -std=c11 -D_GNU_SOURCE \
                -Wall -Wextra -Wno-unused-parameter -static
AARCH64_TARGETS = aarch64 aarch64-sve
AARCH64_FLAGS_aarch64 =
AARCH64_FLAGS_aarch64-sve = -march=armv8.2-a+sve
aarch64: $(foreach t,$(AARCH64_TARGETS),build/$(t)/test_fastmath build/$(t)/test_force_loop)
define AARCH64_TEST
build/$(1)/test_%: tests/test_%.c src/fastmath_table.c $$(wildcard src/*.h)
	@mkdir -p $$(@D)
	$$(AARCH64_CC) $$(AARCH64_FLAGS) $$(AARCH64_FLAGS_$(1)) -fopt-info-vec-optimized=$$@.vec \
	    -o $$@ $$< src/fastmath_table.c -lm
endef
$(foreach t,$(AARCH64_TARGETS),$(eval $(call AARCH64_TEST,$(t))))

# the engine under AddressSanitizer and UndefinedBehaviorSanitizer, for the fuzz tests
# (tests/engine/test_fuzz.py): any report ends the run with exit 99; line tables only (-g1) are
# all a report's stack needs, and integrate.c compiles in three quarters of the time; every
# scene takes the advance's general kernel (SEDSIM_ANY_KERNEL_ONLY, integrate.c: the same code
# as the sediment kernels, which fix its switches), and integrate.c compiles in less than half
SANITIZE = -O1 -g1 -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer \
           -DSEDSIM_ANY_KERNEL_ONLY
SAN_OBJ = $(SRC:src/%.c=build/sanitize/obj/%.o)
sanitize: build/sanitize/sedsim
build/sanitize/sedsim: $(SAN_OBJ)
	$(CC) $(filter-out -O%,$(CFLAGS)) $(SANITIZE) -o $@ $(SAN_OBJ) $(LDLIBS)
build/sanitize/obj/%.o: src/%.c $(wildcard src/*.h)
	@mkdir -p $(@D)
	$(CC) $(filter-out -O%,$(CFLAGS)) $(SANITIZE) -c -o $@ $<

build/obj/%.o: src/%.c $(wildcard src/*.h)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(KERNEL_DEFINES) -c -o $@ $<

# the kernels' sources again for each vector extension (kernels.h, collision_kernels.h)
define KERNEL_OBJECT
build/obj/$(1)_%.o: src/$(1).c $$(wildcard src/*.h)
	@mkdir -p $$(@D)
	$$(CC) $$(filter-out -march=% -mprefer-vector-width=%,$$(CFLAGS)) $$(KERNEL_FLAGS_$$*) \
	    -DKERNEL_VARIANT=$$* -c -o $$@ $$<
endef
$(foreach s,$(KERNEL_SOURCES),$(eval $(call KERNEL_OBJECT,$(s))))

clean:
	rm -rf build

.PHONY: all clean tests sanitize aarch64
