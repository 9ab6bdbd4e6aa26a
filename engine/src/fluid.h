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
    double log_z0;      /* ln z0 */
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

/* Streamwise fluid velocity (m/s) at height z (m) above the bed. Zero at and below the bed,
 * held at its surface value above the depth H. */
HOT_INLINE double fluid_u(const Fluid *f, int profile, double z)
{
    if (profile == PROFILE_TABLE) return fluid_table_u(f, z);
    if (z > f->depth) z = f->depth;
    switch (profile) {
    case PROFILE_UNIFORM: return f->speed;
    case PROFILE_LINEAR: return z > 0 ? f->speed * z / f->depth : 0.0;
    case PROFILE_LOG: { /* taken at z0 or above, so that it is defined and needs no branch */
        double u = f->ustar_kappa * (fast_log(z > f->z0 ? z : f->z0) - f->log_z0);
        return blend(z > f->z0, u, 0.0);
    }
    case PROFILE_POWER: return z > 0 ? f->speed * pow(z / f->depth, f->exponent) : 0.0;
    case PROFILE_TABLE: return fluid_table_u(f, z);
    default: return 0.0;
    }
}

#endif
