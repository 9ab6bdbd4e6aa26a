# Builds build/sedsim with mpicc. `make -C engine` from the root Makefile.
CC = mpicc
PKGS = hdf5 libcjson
CFLAGS ?= -O3 -g
# the force loop is written for vector units; ARCH= (empty) builds for any x86-64
ARCH ?= -march=native -mprefer-vector-width=512
CFLAGS += $(ARCH) -fno-math-errno -fno-trapping-math -fopenmp-simd -std=c11 -D_GNU_SOURCE -Wall -Wextra -Wno-unused-parameter -Werror=implicit-function-declaration \
          $(shell pkg-config --cflags $(PKGS))
LDLIBS = $(shell pkg-config --libs $(PKGS)) -lm
SRC = $(wildcard src/*.c)
OBJ = $(SRC:src/%.c=build/obj/%.o)

# linked under a temporary name and moved into place, so that runs in flight keep their binary
build/sedsim: $(OBJ)
	$(CC) $(CFLAGS) -o $@.tmp $(OBJ) $(LDLIBS)
	mv -f $@.tmp $@

# unit checks of single kernels (run by tests/engine/test_kernels.py)
build/test_fastmath: tests/test_fastmath.c src/fastmath.h src/fastmath_table.h
	$(CC) $(CFLAGS) -o $@ tests/test_fastmath.c -lm

# what one grain costs in each kernel (run by bench/scaling.py)
build/bench_kernels: tests/bench_kernels.c $(filter-out build/obj/sedsim.o,$(OBJ)) $(wildcard src/*.h)
	$(CC) $(CFLAGS) -o $@ tests/bench_kernels.c $(filter-out build/obj/sedsim.o,$(OBJ)) $(LDLIBS)

tests: build/test_fastmath build/bench_kernels

build/obj/%.o: src/%.c $(wildcard src/*.h) | build/obj
	$(CC) $(CFLAGS) -c -o $@ $<

build/obj:
	mkdir -p $@

clean:
	rm -rf build

.PHONY: clean tests
