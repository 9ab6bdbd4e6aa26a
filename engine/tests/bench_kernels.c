/* bench_kernels.c: what one grain costs in the engine's kernels, in nanoseconds, measured on a
 * scene given like sedsim's (SCENE.json and key=value overrides). Used by bench/scaling.py to
 * show where the time of a particle-step goes; prints one JSON object.
 *
 *   build/bench_kernels [SCENE.json] [key.path=value ...]
 *
 * Each figure is the fastest of many short timed tries (other work on the machine only slows a
 * try down, and some short tries run undisturbed even at a high load):
 *   advance_in_cache   advance_grains (the integrator with its force law, the bed and wrap
 *                      corrections, the checks) on 4096 grains that stay in the caches
 *   force_law          the scene's force law alone, as the advance takes it (forces_of_grains
 *                      on blocks of 256), grains in the caches (alike grains: the program
 *                      refuses a size or density distribution)
 *   fluid_sample       the flow at the grain's centre, top and bottom alone
 *   fast_log, fast_exp, fast_power          one call, as the force loop makes it
 *   sqrt               one square root, for comparison (the drag law works with |u|^2)
 *   libm_log, libm_exp, libm_pow            the C library's, for comparison
 *   memory_pass        reading and writing the six state arrays of 1e6 grains once: the floor
 *                      of a step that touches every grain's state once */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../src/diag.h"
#include "../src/forces.h"
#include "../src/grains.h"
#include "../src/integrate.h"
#include "../src/params.h"
#include "../src/scene_init.h"
#include "../src/scene_load.h"

enum { N_CACHED = 4096, N_MEMORY = 1000000 };

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static volatile double sink; /* keeps results alive */

/* ns per element of `body` over `n` elements repeated `reps` times, the fastest of `tries`: many
 * short tries, so that on a busy machine some of them run undisturbed */
#define TIME_NS(n, reps, tries, body)                                                            \
    ({                                                                                           \
        double best = INFINITY;                                                                  \
        for (int try_ = 0; try_ < (tries); try_++) {                                             \
            double t0_ = now();                                                                  \
            for (int rep_ = 0; rep_ < (reps); rep_++) { body; }                                  \
            double t_ = (now() - t0_) / ((double)(n) * (reps)) * 1e9;                            \
            if (t_ < best) best = t_;                                                            \
        }                                                                                        \
        best;                                                                                    \
    })

/* The force law alone, over alike grains, as the engine's advance takes it: forces_of_grains
 * on blocks of FORCE_BLOCK grains (the engine's BLOCK), in the law's precision (in single, the
 * block's heights and velocities rounded to single first, the forces taken back to double
 * after, as integrate.c's block_forces does), compiled with the sediment law's switches as
 * constants or reading them. The flow alone below: one loop of fluid_sample. As in the engine,
 * results go to local arrays first (the compiler then knows the stores leave the tables alone
 * and makes vector code). */
enum { FORCE_BLOCK = 256 };
typedef struct ForceBlock {
    double u_top[FORCE_BLOCK], u_bottom[FORCE_BLOCK];
    double rate[FORCE_BLOCK], ufx[FORCE_BLOCK], ax[FORCE_BLOCK], ay[FORCE_BLOCK], az[FORCE_BLOCK];
    float z[FORCE_BLOCK], vx[FORCE_BLOCK], vy[FORCE_BLOCK], vz[FORCE_BLOCK];
    float uc_s[FORCE_BLOCK], ut_s[FORCE_BLOCK], ub_s[FORCE_BLOCK];
    float rate_s[FORCE_BLOCK], ax_s[FORCE_BLOCK], ay_s[FORCE_BLOCK], az_s[FORCE_BLOCK];
} ForceBlock;

HOT_INLINE void force_law(const Physics *ph, const ForceLaw law, const Grains *g, size_t n,
                          double *out)
{
    ForceBlock b;
    const Physics p = *ph;
    const bool has_ax = law_has_ax(law), has_ay = law_has_ay(law);
    for (size_t lo = 0; lo < n; lo += FORCE_BLOCK) {
        const size_t m = n - lo < FORCE_BLOCK ? n - lo : FORCE_BLOCK;
        if (law.single) {
            for (size_t j = 0; j < m; j++)
                b.z[j] = (float)g->z[lo + j], b.vx[j] = (float)g->vx[lo + j],
                b.vy[j] = (float)g->vy[lo + j], b.vz[j] = (float)g->vz[lo + j];
            forces_of_grains_single(&p, law, g, lo, m, true, b.z, b.vx, b.vy, b.vz, b.uc_s, b.ut_s,
                                    b.ub_s, b.rate_s, b.ax_s, b.ay_s, b.az_s);
            for (size_t j = 0; j < m; j++) {
                b.rate[j] = b.rate_s[j], b.ufx[j] = b.uc_s[j], b.az[j] = b.az_s[j];
                if (has_ax) b.ax[j] = b.ax_s[j];
                if (has_ay) b.ay[j] = b.ay_s[j];
            }
        } else
            forces_of_grains(&p, law, g, lo, m, true, g->z + lo, g->vx + lo, g->vy + lo,
                             g->vz + lo, b.ufx, b.u_top, b.u_bottom, b.rate, b.ax, b.ay, b.az);
        for (size_t j = 0; j < m; j++)
            out[lo + j] = b.rate[j] + b.ufx[j] + (has_ax ? b.ax[j] : 0.0) +
                          (has_ay ? b.ay[j] : 0.0) + b.az[j];
    }
}
HOT_INLINE void flow(const Physics *ph, const ForceLaw law, const Grains *g, size_t n,
                     double *out)
{
    double local[N_CACHED];
    const Physics p = *ph;
    for (size_t i = 0; i < n; i++) {
        FluidSample u = fluid_sample(&p, law, g, 0, g->z[i]);
        local[i] = u.centre + u.top + u.bottom;
    }
    memcpy(out, local, n * sizeof *out);
}
__attribute__((noinline)) static void force_law_sediment(const Physics *ph, const Grains *g,
                                                         size_t n, double *out)
{
    if (ph->law.single) force_law(ph, sediment_law_single, g, n, out);
    else force_law(ph, sediment_law, g, n, out);
}
__attribute__((noinline)) static void force_law_any(const Physics *ph, const Grains *g, size_t n,
                                                    double *out)
{
    force_law(ph, ph->law, g, n, out);
}
__attribute__((noinline)) static void flow_sediment(const Physics *ph, const Grains *g, size_t n,
                                                    double *out)
{
    flow(ph, sediment_law, g, n, out);
}
__attribute__((noinline)) static void flow_any(const Physics *ph, const Grains *g, size_t n,
                                               double *out)
{
    flow(ph, ph->law, g, n, out);
}

#define UNARY(name, expr)                                                                        \
    __attribute__((noinline)) static void name(const double *restrict x, double *restrict out,   \
                                               size_t n)                                         \
    {                                                                                            \
        for (size_t i = 0; i < n; i++) out[i] = expr;                                            \
    }
UNARY(loop_fast_log, fast_log(x[i]))
UNARY(loop_fast_exp, fast_exp(x[i]))
UNARY(loop_fast_power, fast_power(x[i], 0.687))
UNARY(loop_sqrt, sqrt(x[i]))
UNARY(loop_libm_log, log(x[i]))
UNARY(loop_libm_exp, exp(x[i]))
UNARY(loop_libm_pow, pow(x[i], 0.687))

__attribute__((noinline)) static void memory_pass(double *const a[6], size_t n, double dt)
{
    double *restrict x = a[0], *restrict y = a[1], *restrict z = a[2];
    double *restrict vx = a[3], *restrict vy = a[4], *restrict vz = a[5];
    for (size_t i = 0; i < n; i++) {
        vz[i] -= 9.81 * dt;
        x[i] += vx[i] * dt, y[i] += vy[i] * dt, z[i] += vz[i] * dt;
    }
}

int main(int argc, char **argv)
{
    const char *scene_path = argc > 1 && !strchr(argv[1], '=') ? argv[1] : NULL;
    int first = scene_path ? 2 : 1;
    Diag d = {0};
    Scene scene;
    cJSON *resolved = NULL;
    char *count = "particles.count=4096";
    char **over = calloc((size_t)argc + 1, sizeof *over);
    int n_over = 0;
    for (int i = first; i < argc; i++) over[n_over++] = argv[i];
    over[n_over++] = count; /* the grains must stay in the caches */
    if (scene_load(&scene, &resolved, NULL, scene_path, n_over, over, &d) != 0 ||
        scene_check(&scene, &d) != 0) {
        diag_print(&d, stderr);
        return 2;
    }
    Grains g;
    grains_alloc(&g, (size_t)scene.count);
    if (scene_place_grains(&scene, &g, &d) != 0) {
        diag_print(&d, stderr);
        return 2;
    }
    forces_grain_constants(&scene, &g, 0, g.n);
    for (size_t i = 1; i < g.n; i++)
        if (g.diameter[i] != g.diameter[0] || g.density[i] != g.density[0]) {
            fprintf(stderr, "bench_kernels: times alike grains only (one diameter, one density)\n");
            return 2;
        }
    g.constants_mask = 0;
    Stepper st;
    stepper_init(&st, &scene);
    const bool sediment = is_sediment_law(&st.physics.law);
    const size_t n = g.n;
    /* grains slower than the flow, so that drag and lift do work */
    for (size_t i = 0; i < n; i++)
        g.vx[i] = 0.5 * fluid_u(&st.physics.fluid, st.physics.law.profile, g.z[i]);
    double *out = malloc(n * sizeof *out), *x = malloc(n * sizeof *x);
    const int tries = 1400; /* of one pass over the grains each, some 10-100 us */

    double advance = TIME_NS(n, 1, 140, advance_grains(&st, &g, 0, n));
    double law = sediment ? TIME_NS(n, 1, tries, force_law_sediment(&st.physics, &g, n, out))
                          : TIME_NS(n, 1, tries, force_law_any(&st.physics, &g, n, out));
    double sample = sediment ? TIME_NS(n, 1, tries, flow_sediment(&st.physics, &g, n, out))
                             : TIME_NS(n, 1, tries, flow_any(&st.physics, &g, n, out));
    for (size_t i = 0; i < n; i++) x[i] = 1e-3 + 50.0 * (double)i / (double)n; /* like Re */
    double t_log = TIME_NS(n, 1, tries, loop_fast_log(x, out, n));
    double t_pow = TIME_NS(n, 1, tries, loop_fast_power(x, out, n));
    double t_sqrt = TIME_NS(n, 1, tries, loop_sqrt(x, out, n));
    double t_llog = TIME_NS(n, 1, tries, loop_libm_log(x, out, n));
    double t_lpow = TIME_NS(n, 1, tries, loop_libm_pow(x, out, n));
    for (size_t i = 0; i < n; i++) x[i] = -5.0 + 10.0 * (double)i / (double)n;
    double t_exp = TIME_NS(n, 1, tries, loop_fast_exp(x, out, n));
    double t_lexp = TIME_NS(n, 1, tries, loop_libm_exp(x, out, n));
    sink = out[n / 2];

    double *state[6];
    for (int k = 0; k < 6; k++) {
        state[k] = malloc(N_MEMORY * sizeof(double));
        for (size_t i = 0; i < N_MEMORY; i++) state[k][i] = 1e-3 * (double)k;
    }
    double memory = TIME_NS(N_MEMORY, 1, 7, memory_pass(state, N_MEMORY, scene.dt));
    sink = state[2][N_MEMORY / 2];

    printf("{\"grains_in_cache\": %zu, \"force_law\": \"%s\", \"integrator\": \"%s\", "
           "\"advance_in_cache\": %.3f, \"force_law_ns\": %.3f, \"fluid_sample\": %.3f, "
           "\"fast_log\": %.3f, \"fast_exp\": %.3f, \"fast_power\": %.3f, \"sqrt\": %.3f, "
           "\"libm_log\": %.3f, \"libm_exp\": %.3f, \"libm_pow\": %.3f, \"memory_pass\": %.3f}\n",
           n, sediment ? "sediment" : "other",
           choice_name("time.integrator", scene.integrator), advance, law, sample, t_log, t_exp,
           t_pow, t_sqrt, t_llog, t_lexp, t_lpow, memory);
    return 0;
}
