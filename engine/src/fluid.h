/* fluid.h: the carrier flow, a streamwise velocity u(z) that depends on the height z above the
 * bed only (u along +x; no vertical or spanwise flow). */
#ifndef SEDSIM_FLUID_H
#define SEDSIM_FLUID_H

#include <math.h>

#include "scene.h"

#define VON_KARMAN 0.41

typedef struct Fluid {
    int profile;        /* enum FluidProfile */
    double speed;       /* U, m/s (uniform, linear, power) */
    double ustar_kappa; /* u_star / kappa, m/s (log) */
    double z0;          /* roughness length k_s/30, m (log) */
    double depth;       /* H, m */
    double exponent;    /* p (power) */
} Fluid;

void fluid_init(Fluid *f, const Scene *s);

/* Streamwise fluid velocity (m/s) at height z (m) above the bed. Zero at and below the bed,
 * held at its surface value above the depth H. */
static inline double fluid_u(const Fluid *f, double z)
{
    if (z > f->depth) z = f->depth;
    switch (f->profile) {
    case PROFILE_UNIFORM: return f->speed;
    case PROFILE_LINEAR: return z > 0 ? f->speed * z / f->depth : 0.0;
    case PROFILE_LOG: return z > f->z0 ? f->ustar_kappa * log(z / f->z0) : 0.0;
    case PROFILE_POWER: return z > 0 ? f->speed * pow(z / f->depth, f->exponent) : 0.0;
    default: return 0.0;
    }
}

#endif
