/* fluid.h: the carrier flow, a streamwise velocity u(z) that depends on the height z above the
 * bed only (u along +x; no vertical or spanwise flow). */
#ifndef SEDSIM_FLUID_H
#define SEDSIM_FLUID_H

#include <math.h>

#include "fastmath.h"
#include "scene.h"

#define VON_KARMAN 0.41

typedef struct Fluid {
    int profile;        /* enum FluidProfile (the same as the force law's) */
    double speed;       /* U, m/s (uniform, linear, power) */
    double ustar_kappa; /* u_star / kappa, m/s (log) */
    double z0;          /* roughness length k_s/30, m (log) */
    double log_z0;      /* ln z0, as fast_log gives it */
    float log_z0_single; /* the same by fast_log_single */
    double depth;       /* H, m */
    double exponent;    /* p (power) */
    int rows;           /* table: samples of u(z), z increasing */
    const double *table_z, *table_u;
} Fluid;

/* Linear interpolation in the table; from (0, 0) to the first sample, held above the last. */
static inline double fluid_table_u(const Fluid *f, double z)
{
    if (z <= 0.0) return 0.0;
    const double *zs = f->table_z, *us = f->table_u;
    if (z <= zs[0]) return us[0] * z / zs[0];
    if (z >= zs[f->rows - 1]) return us[f->rows - 1];
    int lo = 0, hi = f->rows - 1;
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (zs[mid] <= z) lo = mid;
        else hi = mid;
    }
    return us[lo] + (us[hi] - us[lo]) * (z - zs[lo]) / (zs[hi] - zs[lo]);
}

void fluid_init(Fluid *f, const Scene *s);

/* fluid_u(f, profile, z), the velocity at height z, is written with the force law, in both
 * precisions: forces_real.h. */

#endif
