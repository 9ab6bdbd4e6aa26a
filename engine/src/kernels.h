/* kernels.h: one binary, the advance compiled for each vector extension, one picked at start.
 *
 * integrate.c is compiled generically (the base target, x86-64-v2 by default) and, on x86-64,
 * again as variants for x86-64-v3 (AVX2 and FMA) and x86-64-v4 (AVX-512): the same source, so
 * the kernels stay written once. The first advance picks the best variant the CPU runs, or the
 * one the environment names (SEDSIM_KERNELS=generic, x86-64-v3 or x86-64-v4: to measure an older
 * CPU's speed on a newer one, or to compare results). Variants differ only in rounding (fused
 * multiply-adds where the CPU has them). */
#ifndef SEDSIM_KERNELS_H
#define SEDSIM_KERNELS_H

#include <stddef.h>

#include "integrate.h"

AdvanceResult advance_grains_generic(Stepper *st, Grains *g, size_t lo, size_t hi);
AdvanceResult advance_grains_v3(Stepper *st, Grains *g, size_t lo, size_t hi);
AdvanceResult advance_grains_v4(Stepper *st, Grains *g, size_t lo, size_t hi);

/* The name of the variant the advance runs (picking it if no advance ran yet). */
const char *kernels_chosen(void);
/* The variants built into this binary and whether this CPU runs each, as text for --version:
 * "generic, x86-64-v3, x86-64-v4 (not on this CPU)". */
void kernels_describe(char *out, size_t n);
/* The instruction set the generic kernels are built for (the build's ARCH, from the compiler's
 * predefined macros): "x86-64-v2" by default on x86-64, "aarch64" on ARM. */
const char *kernels_generic_target(void);

#endif
