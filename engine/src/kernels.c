#include "kernels.h"

#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "errors.h"

typedef AdvanceResult (*AdvanceFn)(Stepper *, Grains *, size_t, size_t);

typedef struct Variant {
    const char *name;
    AdvanceFn advance;
    bool runs_here;
} Variant;

/* the variants built, weakest first (the Makefile says which with SEDSIM_KERNEL_V3, _V4) */
static int variants(Variant out[3])
{
    int n = 0;
    out[n++] = (Variant){"generic", advance_grains_generic, true};
#if defined(__x86_64__) && (defined(SEDSIM_KERNEL_V3) || defined(SEDSIM_KERNEL_V4))
    __builtin_cpu_init();
#endif
#ifdef SEDSIM_KERNEL_V3
    out[n++] = (Variant){"x86-64-v3", advance_grains_v3, __builtin_cpu_supports("x86-64-v3") > 0};
#endif
#ifdef SEDSIM_KERNEL_V4
    out[n++] = (Variant){"x86-64-v4", advance_grains_v4, __builtin_cpu_supports("x86-64-v4") > 0};
#endif
    return n;
}

static AdvanceFn chosen;
static const char *chosen_name;

static void choose(void)
{
    Variant v[3];
    const int n = variants(v);
    const char *wanted = getenv("SEDSIM_KERNELS");
    int pick = 0;
    if (wanted && *wanted) {
        pick = -1;
        for (int k = 0; k < n; k++)
            if (!strcmp(wanted, v[k].name)) pick = k;
        char built[160];
        kernels_describe(built, sizeof built);
        if (pick < 0)
            die(EXIT_BAD_INPUT, "SEDSIM_KERNELS=%s is not a kernel variant of this binary; "
                "allowed: %s", wanted, built);
        if (!v[pick].runs_here)
            die(EXIT_BAD_INPUT, "SEDSIM_KERNELS=%s: this CPU does not run that variant; "
                "allowed: %s", wanted, built);
    } else
        for (int k = 0; k < n; k++)
            if (v[k].runs_here) pick = k;
    chosen = v[pick].advance;
    chosen_name = v[pick].name;
}

const char *kernels_chosen(void)
{
    if (!chosen) choose();
    return chosen_name;
}

void kernels_describe(char *out, size_t n)
{
    Variant v[3];
    const int count = variants(v);
    size_t used = 0;
    out[0] = '\0';
    for (int k = 0; k < count && used < n; k++)
        used += (size_t)snprintf(out + used, n - used, "%s%s%s", k ? ", " : "", v[k].name,
                                 v[k].runs_here ? "" : " (not on this CPU)");
}

const char *kernels_generic_target(void)
{
#if defined(__x86_64__) && defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VL__)
    return "x86-64-v4";
#elif defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__) && defined(__BMI2__)
    return "x86-64-v3";
#elif defined(__x86_64__) && defined(__SSE4_2__) && defined(__POPCNT__)
    return "x86-64-v2";
#elif defined(__x86_64__)
    return "x86-64";
#elif defined(__aarch64__) && defined(__ARM_FEATURE_SVE)
    return "aarch64 (SVE)";
#elif defined(__aarch64__)
    return "aarch64";
#else
    return "this machine's base target";
#endif
}

AdvanceResult advance_grains(Stepper *st, Grains *g, size_t lo, size_t hi)
{
    if (!chosen) choose();
    return chosen(st, g, lo, hi);
}
