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

/* Contact with the rough bed: fixed grains of diameter D on a square lattice (spacing a, a
 * whole number of them across the periodic box), resting on the floor z = 0 (centres at
 * z = D/2). A grain that touches one while approaching it bounces off along the line of centres
 * with restitution e (the bed grain does not move). The 3 x 3 lattice sites around the grain
 * are all it can touch. */
static inline void bed_rough_contact(double x[3], double v[3], double radius, double bed_d,
                                     double spacing_x, double spacing_y, double e)
{
    double bed_r = 0.5 * bed_d;
    if (x[2] - radius >= bed_d) return;
    long cx = (long)floor(x[0] / spacing_x), cy = (long)floor(x[1] / spacing_y);
    for (long a = cx - 1; a <= cx + 1; a++)
        for (long b = cy - 1; b <= cy + 1; b++) {
            double nx = ((double)a + 0.5) * spacing_x - x[0];
            double ny = ((double)b + 0.5) * spacing_y - x[1];
            double nz = bed_r - x[2];
            double dist2 = nx * nx + ny * ny + nz * nz, reach = radius + bed_r;
            if (dist2 >= reach * reach) continue;
            double dist = sqrt(dist2);
            nx /= dist, ny /= dist, nz /= dist; /* from the grain to the bed grain */
            double vn = v[0] * nx + v[1] * ny + v[2] * nz;
            if (vn <= 0.0) continue; /* already moving away */
            v[0] -= (1.0 + e) * vn * nx;
            v[1] -= (1.0 + e) * vn * ny;
            v[2] -= (1.0 + e) * vn * nz;
        }
}

/* Whether a grain at (x, y, z) may touch the rough bed: whether it is within reach of the bed
 * grain nearest to it along the bed (every other one is farther along the bed, at the same
 * height difference). Branch-free, for the advance's vector pass, which hands only the grains
 * it flags to bed_rough_contact. The lattice is found with the inverse spacings (a product,
 * not a quotient); the margin covers their rounding, so that no grain that touches is missed. */
static inline int bed_rough_near(double x, double y, double z, double radius, double bed_d,
                                 double spacing_x, double spacing_y, double per_x, double per_y)
{
    const double bed_r = 0.5 * bed_d, reach = radius + bed_r;
    const double nx = x - (floor(x * per_x) + 0.5) * spacing_x;
    const double ny = y - (floor(y * per_y) + 0.5) * spacing_y;
    const double nz = z - bed_r;
    return nx * nx + ny * ny + nz * nz < reach * reach * (1.0 + 1e-9);
}

/* The lid at z = Lz: a grain reaching it is mirrored back with restitution e. */
static inline void top_wall_contact(double x[3], double v[3], double radius, double top, double e)
{
    if (x[2] + radius <= top || v[2] <= 0.0) return;
    x[2] = 2.0 * (top - radius) - x[2];
    v[2] = -e * v[2];
}

#endif
