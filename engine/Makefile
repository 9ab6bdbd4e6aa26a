# Builds build/sedsim with mpicc. `make -C engine` from the root Makefile.
CC = mpicc
PKGS = hdf5 libcjson
CFLAGS ?= -O3 -g
CFLAGS += -std=c11 -D_GNU_SOURCE -Wall -Wextra -Wno-unused-parameter -Werror=implicit-function-declaration \
          $(shell pkg-config --cflags $(PKGS))
LDLIBS = $(shell pkg-config --libs $(PKGS)) -lm
SRC = $(wildcard src/*.c)
OBJ = $(SRC:src/%.c=build/obj/%.o)

build/sedsim: $(OBJ)
	$(CC) $(CFLAGS) -o $@ $(OBJ) $(LDLIBS)

build/obj/%.o: src/%.c $(wildcard src/*.h) | build/obj
	$(CC) $(CFLAGS) -c -o $@ $<

build/obj:
	mkdir -p $@

clean:
	rm -rf build

.PHONY: clean
