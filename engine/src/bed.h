/* bed.h: contact of a grain with the bed: the flat floor at z = 0, the fixed grains of a rough
 * bed (a random layer, or a regular lattice) on it, and the lid.
 *
 * Every contact is an impulse: the normal one reverses the approach times the restitution e,
 * and with friction the tangential one (Coulomb, as in Walton's hard-sphere model with a
 * sticking limit) acts at the contact point, so that it also turns the grain. A grain resting on
 * the bed gets one small normal impulse per step (what keeps it from sinking), and with it the
 * friction a resting contact gives. */
#ifndef SEDSIM_BED_H
#define SEDSIM_BED_H

#include <math.h>
#include <stdbool.h>
#include <stddef.h>

/* Friction at a bed contact: Coulomb sliding friction mu, and a rolling resistance mu_roll (a
 * torque mu_roll |F_n| r against rolling). k = m_eff r^2 / I is the grain's ratio of
 * translational to rotational inertia about its contact point's lever (5/2 for a solid sphere
 * without added mass). */
typedef struct BedFriction {
    double mu, mu_roll, k;
} BedFriction;

/* The tangential impulse of a contact whose normal impulse changed the grain's velocity by
 * dvn (m/s, >= 0) along the unit normal n (from the bed towards the grain's centre). The
 * contact point lies at -radius n from the centre and does not move. The impulse that stops
 * the slip there is taken if it lies within mu dvn (the contact sticks); else the slip is
 * slowed by mu dvn (it slides). A sticking contact rolls: the rolling resistance then slows the
 * rolling motion by up to mu_roll dvn k / (1 + k) (a rolling sphere decelerates at 5/7 of the
 * rolling-resistance force per mass), and stops it if that is all of it; on a sliding contact
 * its torque slows the spin alone (by up to mu_roll dvn k / radius), as a rolling-resistance
 * torque opposes the grain's turning whether the contact slides or not. lever: the time the
 * changed velocity has moved the grain in this step (s). */
static inline void bed_friction(const BedFriction *f, const double n[3], double dvn, double radius,
                                double lever, double x[3], double v[3], double w[3])
{
    if (dvn <= 0.0 || f->mu <= 0.0) return;
    /* the contact point's velocity, w x (-radius n), and its tangential part: the slip */
    double c[3] = {v[0] - radius * (w[1] * n[2] - w[2] * n[1]),
                   v[1] - radius * (w[2] * n[0] - w[0] * n[2]),
                   v[2] - radius * (w[0] * n[1] - w[1] * n[0])};
    const double cn = c[0] * n[0] + c[1] * n[1] + c[2] * n[2];
    for (int k = 0; k < 3; k++) c[k] -= cn * n[k];
    const double slip = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    /* velocity change that stops the slip, and the Coulomb limit */
    double scale = 1.0 / (1.0 + f->k);
    const double limit = f->mu * dvn;
    const bool sticks = scale * slip <= limit;
    if (!sticks) scale = limit / slip;
    double dv[3];
    for (int k = 0; k < 3; k++) dv[k] = -scale * c[k];
    /* the impulse at -radius n turns the grain: dw = -(k / radius) n x dv */
    const double kr = f->k / radius;
    w[0] -= kr * (n[1] * dv[2] - n[2] * dv[1]);
    w[1] -= kr * (n[2] * dv[0] - n[0] * dv[2]);
    w[2] -= kr * (n[0] * dv[1] - n[1] * dv[0]);
    for (int k = 0; k < 3; k++) v[k] += dv[k], x[k] += dv[k] * lever;
    if (f->mu_roll <= 0.0) return;
    if (!sticks) { /* sliding: the rolling resistance's torque slows the spin alone, by up to
                    * mu_roll dvn k / radius about the tangential axes */
        const double wn = w[0] * n[0] + w[1] * n[1] + w[2] * n[2];
        double wt[3] = {w[0] - wn * n[0], w[1] - wn * n[1], w[2] - wn * n[2]};
        const double turning = sqrt(wt[0] * wt[0] + wt[1] * wt[1] + wt[2] * wt[2]);
        if (turning <= 0.0) return;
        const double cut = f->mu_roll * dvn * kr;
        const double keep = cut >= turning ? 0.0 : 1.0 - cut / turning;
        for (int k = 0; k < 3; k++) w[k] = wn * n[k] + keep * wt[k];
        return;
    }
    /* rolling: slow the tangential velocity and the spin about the tangential axes together
     * (the contact keeps sticking), by up to mu_roll dvn k / (1 + k) */
    const double vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    double t[3] = {v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]};
    const double rolling = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
    if (rolling <= 0.0) return;
    const double cut = f->mu_roll * dvn * f->k / (1.0 + f->k);
    const double keep = cut >= rolling ? 0.0 : 1.0 - cut / rolling;
    const double wn = w[0] * n[0] + w[1] * n[1] + w[2] * n[2];
    for (int k = 0; k < 3; k++) {
        v[k] -= (1.0 - keep) * t[k];
        x[k] -= (1.0 - keep) * t[k] * lever;
        w[k] = wn * n[k] + keep * (w[k] - wn * n[k]);
    }
}

/* Contact with the flat floor at z = 0. The grain touches it when its centre is within one
 * radius of it. The impact is placed inside the step: the centre's height over the step is
 * taken as z0 + vz0 t + az t^2/2 with the step's mean vertical acceleration, so impacts under
 * gravity alone are placed exactly. At the impact the normal velocity reverses times e, the
 * along-bed velocity is kept times e_t, and the rest of the step is flown with the same
 * acceleration. A grain that would hit again within the same step rests on the floor. Then
 * the friction of the normal impulse (the change the floor made to vz) acts. */
static inline void bed_flat_contact(double z_start, double vz_start, double x[3], double v[3],
                                    double w[3], double dt, double radius, double e, double e_t,
                                    const BedFriction *f)
{
    if (x[2] >= radius) return;
    const double vz_free = v[2]; /* what the step gave without the floor */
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
    if (!f) return;
    /* an impact acts at t_hit; a grain resting through the step feels the floor throughout */
    static const double up[3] = {0.0, 0.0, 1.0};
    bed_friction(f, up, v[2] - vz_free, radius, gap > 0.0 ? rest : 0.5 * dt, x, v, w);
}

/* Contact with one fixed bed grain at height bz of radius br; (dx, dy) is the grain's offset
 * from it along the bed, already taken to the nearest periodic image. A grain that touches it
 * while approaching is set onto its surface and bounces off along the line of centres with
 * restitution e (the bed grain does not move), with the friction of that impulse. */
static inline void bed_grain_contact(double dx, double dy, double bz, double br, double x[3],
                                     double v[3], double w[3], double radius, double e,
                                     const BedFriction *f, double lever)
{
    double n[3] = {dx, dy, x[2] - bz}; /* from the bed grain to the grain */
    const double dist2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2], reach = radius + br;
    if (dist2 >= reach * reach) return;
    const double dist = sqrt(dist2);
    for (int k = 0; k < 3; k++) n[k] /= dist;
    const double vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    if (vn >= 0.0) return; /* already moving away */
    /* out of the overlap, onto the bed grain's surface, and bounced */
    const double dvn = -(1.0 + e) * vn;
    for (int k = 0; k < 3; k++) x[k] += (reach - dist) * n[k], v[k] += dvn * n[k];
    if (f) bed_friction(f, n, dvn, radius, lever, x, v, w);
}

/* The regular lattice: fixed grains of diameter D on a square lattice (spacing a, a whole
 * number of them across the periodic box), resting on the floor (centres at z = D/2). The
 * 3 x 3 lattice sites around the grain are all it can touch. */
static inline void bed_lattice_contact(double x[3], double v[3], double w[3], double radius,
                                       double bed_d, double spacing_x, double spacing_y, double e,
                                       const BedFriction *f, double lever)
{
    double bed_r = 0.5 * bed_d;
    if (x[2] - radius >= bed_d) return;
    long cx = (long)floor(x[0] / spacing_x), cy = (long)floor(x[1] / spacing_y);
    for (long a = cx - 1; a <= cx + 1; a++)
        for (long b = cy - 1; b <= cy + 1; b++)
            bed_grain_contact(x[0] - ((double)a + 0.5) * spacing_x,
                              x[1] - ((double)b + 0.5) * spacing_y, bed_r, bed_r, x, v, w, radius,
                              e, f, lever);
}

/* The random rough bed: fixed grains of several sizes placed at random (scene.c builds it),
 * over a patch that repeats along x and y (a whole number of patches across the box), filed in
 * a 2-D grid of cells over the patch (the grains of cell c are first[c] .. first[c + 1] - 1). A
 * grain can touch one only when its bottom is below the crest, the highest top of a bed grain:
 * that one comparison is the vector pass's flag. */
typedef struct RoughBed {
    size_t n;
    double *x, *y, *z, *r;   /* m, sorted by cell */
    double patch[2];         /* m: the bed repeats with these periods along x and y */
    long cells[2];           /* cells across the patch */
    double per_cell[2];      /* cells per metre */
    size_t *first;           /* cells[0] * cells[1] + 1 */
    double crest;            /* m */
    double largest_r;        /* m: the largest bed grain's radius */
} RoughBed;

/* Contact with the random bed: every bed grain within reach of the grain along the bed. */
static inline void bed_rough_contact(const RoughBed *bed, double x[3], double v[3], double w[3],
                                     double radius, double e, const BedFriction *f, double lever)
{
    if (x[2] - radius >= bed->crest) return;
    const double reach = radius + bed->largest_r;
    long lo[2], hi[2];
    const double at[2] = {x[0], x[1]};
    for (int k = 0; k < 2; k++) {
        lo[k] = (long)floor((at[k] - reach) * bed->per_cell[k]);
        hi[k] = (long)floor((at[k] + reach) * bed->per_cell[k]);
        if (hi[k] - lo[k] >= bed->cells[k]) hi[k] = lo[k] + bed->cells[k] - 1; /* a small patch */
    }
    for (long a = lo[0]; a <= hi[0]; a++) {
        const long ca = ((a % bed->cells[0]) + bed->cells[0]) % bed->cells[0];
        const double shift_x = (double)((a - ca) / bed->cells[0]) * bed->patch[0];
        for (long b = lo[1]; b <= hi[1]; b++) {
            const long cb = ((b % bed->cells[1]) + bed->cells[1]) % bed->cells[1];
            const double shift_y = (double)((b - cb) / bed->cells[1]) * bed->patch[1];
            const size_t cell = (size_t)(ca * bed->cells[1] + cb);
            for (size_t j = bed->first[cell]; j < bed->first[cell + 1]; j++) {
                /* the bed grain's image in the cell column a, b */
                const double dx = x[0] - (bed->x[j] + shift_x);
                const double dy = x[1] - (bed->y[j] + shift_y);
                bed_grain_contact(dx, dy, bed->z[j], bed->r[j], x, v, w, radius, e, f, lever);
            }
        }
    }
}

/* The lid at z = Lz: a grain reaching it is mirrored back with restitution e. */
static inline void top_wall_contact(double x[3], double v[3], double radius, double top, double e)
{
    if (x[2] + radius <= top || v[2] <= 0.0) return;
    x[2] = 2.0 * (top - radius) - x[2];
    v[2] = -e * v[2];
}

#endif
