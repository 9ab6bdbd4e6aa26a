/* bed.h: contact of a grain with the flat bed at z = 0.
 *
 * The grain touches the bed when its centre is within one radius of it. The impact is placed
 * inside the step: the centre's height over the step is taken as z0 + vz0 t + az t^2/2 with the
 * step's mean vertical acceleration, so impacts under gravity alone are placed exactly. At the
 * impact the normal velocity reverses times e, the along-bed velocity is kept times e_t, and the
 * rest of the step is flown with the same acceleration. A grain that would hit again within
 * the same step rests on the bed. */
#ifndef SEDSIM_BED_H
#define SEDSIM_BED_H

#include <math.h>

static inline void bed_flat_contact(double z_start, double vz_start, double x[3], double v[3],
                                    double dt, double radius, double e, double e_t)
{
    if (x[2] >= radius) return;
    double az = (v[2] - vz_start) / dt;
    double gap = z_start - radius; /* height of the grain's bottom above the bed at the start */
    double t_hit = 0.0;
    if (gap > 0.0) {
        double disc = vz_start * vz_start - 2.0 * az * gap;
        double q = -vz_start + sqrt(disc > 0.0 ? disc : 0.0);
        t_hit = q > 0.0 ? 2.0 * gap / q : dt;
        if (t_hit > dt) t_hit = dt;
    }
    double vz_hit = vz_start + az * t_hit;
    if (vz_hit > 0.0) vz_hit = 0.0;
    double rest = dt - t_hit;
    double vz_out = -e * vz_hit;
    /* the along-bed velocity loses (1 - e_t) of itself at the impact; the step's end value
     * stands for the value at the impact (along-bed forces change it little within a step) */
    double lost = 1.0 - e_t;
    for (int k = 0; k < 2 && lost > 0.0; k++) {
        x[k] -= lost * v[k] * rest;
        v[k] -= lost * v[k];
    }
    x[2] = radius + vz_out * rest + 0.5 * az * rest * rest;
    v[2] = vz_out + az * rest;
    if (x[2] < radius) { /* comes back down within this step: rests on the bed */
        x[2] = radius;
        if (v[2] < 0.0) v[2] = 0.0;
    }
}

#endif
