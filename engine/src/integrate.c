/* integrate.c: the integrators, each written for one grain, and the loop around them.
 *
 * euler        x += v dt,  v += a dt                      (both from the old state)
 * nsv          v += a dt,  x += v_new dt (+ a dt^2 / 2)   (the lesson's update)
 * verlet       velocity Verlet; the drag at the end of the step is taken at the predicted
 *              velocity v + a dt (Heun's method in v)
 * rk4          classic fourth-order Runge-Kutta on (x, v)
 * exponential  exponential midpoint: the step is solved exactly for a linear drag relaxation
 *              dv/dt = rate (u_f - v) + a_other with rate, u_f and a_other taken at the
 *              predicted mid-step state. Exact for Stokes drag in a uniform or still fluid and
 *              stable at any dt, since each step multiplies the velocity error by exp(-rate dt).
 */
#include "integrate.h"

#include <math.h>

#include "bed.h"
#include "scene_init.h"

void stepper_init(Stepper *st, const Scene *s)
{
    physics_init(&st->physics, s);
    st->integrator = s->integrator;
    st->dt = s->dt;
    st->nsv_half_term = s->nsv_half_term;
    st->bed_kind = s->bed_kind;
    st->bed_restitution = s->bed_restitution;
    st->bed_tangential_restitution = s->bed_tangential_restitution;
    st->length_x = s->domain_size[0];
    st->length_y = s->domain_size[1];
    st->wrap_x = true;
    st->max_speed = s->max_speed;
    st->top = s->top == TOP_WALL ? s->domain_size[2] : INFINITY;
    st->bed_grain_diameter = bed_grain_size(s);
    st->bed_spacing_x = s->domain_size[0] / fmax(1.0, nearbyint(s->domain_size[0] / st->bed_grain_diameter));
    st->bed_spacing_y = s->domain_size[1] / fmax(1.0, nearbyint(s->domain_size[1] / st->bed_grain_diameter));
    st->counters = (ForceCounters){0, 0, 0};
    st->built_x = st->built_y = st->built_z = NULL;
    st->built_lo = 0;
}

int integrator_stages(int integrator)
{
    switch (integrator) {
    case INT_EULER:
    case INT_NSV: return 1;
    case INT_VERLET:
    case INT_EXPONENTIAL: return 2;
    case INT_RK4: return 4;
    }
    return 1;
}

/* Acceleration from its parts at velocity v. */
static inline void total_accel(const Accel *A, const double v[3], double a[3])
{
    a[0] = A->rate * (A->ufx - v[0]) + A->ax;
    a[1] = -A->rate * v[1] + A->ay;
    a[2] = -A->rate * v[2] + A->az;
}

static inline void accel_at(const Physics *ph, const Grains *g, size_t i, const double x[3],
                            const double v[3], double a[3])
{
    Accel A = forces_eval(ph, g, i, x[2], v[0], v[1], v[2]);
    total_accel(&A, v, a);
}

/* phi1(h) = (1 - e^-h)/h and phi2(h) = (e^-h - 1 + h)/h^2, with series near h = 0. */
static inline double phi1(double h)
{
    return h < 1e-2 ? 1.0 - h * (0.5 - h * (1.0 / 6.0 - h * (1.0 / 24.0 - h / 120.0)))
                    : -expm1(-h) / h;
}
static inline double phi2(double h)
{
    return h < 1e-2 ? 0.5 - h * (1.0 / 6.0 - h * (1.0 / 24.0 - h * (1.0 / 120.0 - h / 720.0)))
                    : (h + expm1(-h)) / (h * h);
}

/* One exponential step of length tau from (x, v) with the coefficients of A frozen. */
static inline void exp_step(const Accel *A, const double x[3], const double v[3], double tau,
                            double x1[3], double v1[3])
{
    double a[3];
    total_accel(A, v, a);
    double h = A->rate * tau;
    double p1 = phi1(h) * tau, p2 = phi2(h) * tau * tau;
    for (int k = 0; k < 3; k++) {
        x1[k] = x[k] + v[k] * tau + a[k] * p2;
        v1[k] = v[k] + a[k] * p1;
    }
}

static inline void step_grain(const Stepper *st, const Grains *g, size_t i, double x[3], double v[3])
{
    const Physics *ph = &st->physics;
    const double dt = st->dt;
    double a[3];
    switch (st->integrator) {
    case INT_EULER:
        accel_at(ph, g, i, x, v, a);
        for (int k = 0; k < 3; k++) x[k] += v[k] * dt, v[k] += a[k] * dt;
        break;
    case INT_NSV: {
        accel_at(ph, g, i, x, v, a);
        double half = st->nsv_half_term ? 0.5 * dt * dt : 0.0;
        for (int k = 0; k < 3; k++) {
            v[k] += a[k] * dt;
            x[k] += v[k] * dt + a[k] * half;
        }
        break;
    }
    case INT_VERLET: {
        double vh[3], vp[3], a1[3];
        accel_at(ph, g, i, x, v, a);
        for (int k = 0; k < 3; k++) {
            vh[k] = v[k] + 0.5 * dt * a[k];
            x[k] += vh[k] * dt;
            vp[k] = v[k] + dt * a[k];
        }
        accel_at(ph, g, i, x, vp, a1);
        for (int k = 0; k < 3; k++) v[k] = vh[k] + 0.5 * dt * a1[k];
        break;
    }
    case INT_RK4: {
        double k1[3], k2[3], k3[3], k4[3], xs[3], v2[3], v3[3], v4[3];
        accel_at(ph, g, i, x, v, k1);
        for (int k = 0; k < 3; k++) xs[k] = x[k] + 0.5 * dt * v[k], v2[k] = v[k] + 0.5 * dt * k1[k];
        accel_at(ph, g, i, xs, v2, k2);
        for (int k = 0; k < 3; k++) xs[k] = x[k] + 0.5 * dt * v2[k], v3[k] = v[k] + 0.5 * dt * k2[k];
        accel_at(ph, g, i, xs, v3, k3);
        for (int k = 0; k < 3; k++) xs[k] = x[k] + dt * v3[k], v4[k] = v[k] + dt * k3[k];
        accel_at(ph, g, i, xs, v4, k4);
        for (int k = 0; k < 3; k++) {
            x[k] += dt / 6.0 * (v[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
            v[k] += dt / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
        }
        break;
    }
    case INT_EXPONENTIAL: {
        double xh[3], vh[3];
        Accel A0 = forces_eval(ph, g, i, x[2], v[0], v[1], v[2]);
        exp_step(&A0, x, v, 0.5 * dt, xh, vh);
        Accel Ah = forces_eval(ph, g, i, xh[2], vh[0], vh[1], vh[2]);
        exp_step(&Ah, x, v, dt, x, v);
        break;
    }
    }
}

AdvanceResult advance_grains(Stepper *st, Grains *g, size_t lo, size_t hi)
{
    long first_bad = -1;
    double fastest2 = 0.0, farthest2 = 0.0;
    const double max_speed2 = st->max_speed * st->max_speed;
    for (size_t i = lo; i < hi; i++) {
        double x[3] = {g->x[i], g->y[i], g->z[i]};
        double v[3] = {g->vx[i], g->vy[i], g->vz[i]};
        const double z_start = x[2], vz_start = v[2];
        const double radius = g->radius[i & g->constants_mask];
        step_grain(st, g, i, x, v);
        if (st->bed_kind != BED_NONE) /* the rough bed's grains rest on a flat floor */
            bed_flat_contact(z_start, vz_start, x, v, st->dt, radius, st->bed_restitution,
                             st->bed_tangential_restitution);
        if (st->bed_kind == BED_ROUGH)
            bed_rough_contact(x, v, radius, st->bed_grain_diameter, st->bed_spacing_x,
                              st->bed_spacing_y, st->bed_restitution);
        top_wall_contact(x, v, radius, st->top, st->bed_restitution);
        if (st->wrap_x) wrap_periodic(&x[0], &g->image_x[i], st->length_x);
        wrap_periodic(&x[1], &g->image_y[i], st->length_y);
        g->x[i] = x[0], g->y[i] = x[1], g->z[i] = x[2];
        g->vx[i] = v[0], g->vy[i] = v[1], g->vz[i] = v[2];
        double speed2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        /* NaN fails every comparison, so `!(speed2 <= max)` also catches non-finite states. */
        if (first_bad < 0 && !(speed2 <= max_speed2 && isfinite(x[0] + x[1] + x[2])))
            first_bad = (long)i;
        if (speed2 > fastest2) fastest2 = speed2;
        if (st->built_x) {
            size_t k = i - st->built_lo;
            double dx = nearest_image(x[0] - st->built_x[k], st->length_x);
            double dy = nearest_image(x[1] - st->built_y[k], st->length_y);
            double dz = x[2] - st->built_z[k];
            double d2 = dx * dx + dy * dy + dz * dz;
            if (d2 > farthest2) farthest2 = d2;
        }
    }
    uint64_t evals = (uint64_t)(hi - lo) * (uint64_t)integrator_stages(st->integrator);
    st->counters.force_evaluations += evals;
    if (st->physics.need_fluid) st->counters.fluid_evaluations += evals;
    if (st->physics.need_lift) st->counters.lift_evaluations += evals;
    if (st->physics.need_fluid && (st->physics.need_lift || st->physics.magnus))
        st->counters.fluid_evaluations += 2 * evals; /* at the grain's top and bottom */
    return (AdvanceResult){first_bad, sqrt(fastest2), sqrt(farthest2)};
}
