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
 *
 * The loop around them works on blocks of grains that fit the first-level cache, in passes
 * without branches, which the compiler makes into vector code: the flow at every grain, then
 * the drag and the other forces at the start of the step (the first stage of every
 * integrator; forces_of_grains in forces_real.h), for verlet and
 * exponential the point of their second evaluation and the flow and forces there, then the
 * integrator with the checks (fastest grain, farthest move) and the flag of the grains near the
 * floor, the lid, a side of the box or a rough-bed grain; then the rare bed, lid and
 * periodic-wrap corrections of the grains flagged. The same integrator step serves one grain
 * (step_grain) and the block. The usual sediment force law is compiled with
 * its switches as constants (SEDIMENT_KERNEL); every other scene runs the same code reading
 * them at run time.
 */
#include "integrate.h"

#include <math.h>
#include <string.h>

#include "bed.h"
#include "kernels.h"
#include "params.h"
#include "scene_init.h"

/* This file is compiled generically and, on x86-64, again for each vector extension with
 * KERNEL_VARIANT set (kernels.h): a variant's object holds only the advance, under its name. */
#ifdef KERNEL_VARIANT
#define KERNEL_NAME_(variant) advance_grains_##variant
#define KERNEL_NAME(variant) KERNEL_NAME_(variant)
#define ADVANCE_GRAINS KERNEL_NAME(KERNEL_VARIANT)
#else
#define ADVANCE_GRAINS advance_grains_generic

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
    st->rough_bed = (RoughBed){0};
    if (s->bed_kind == BED_ROUGH) scene_build_bed(s, &st->rough_bed);
    st->bed_friction = bed_friction_on(s) ? s->bed_friction : 0.0;
    st->bed_rolling_friction = s->bed_rolling_friction;
    st->added_mass_density = s->added_mass ? s->added_mass_coefficient * s->fluid_density : 0.0;
    turbulence_init(&st->turbulence, s);
    st->drift_x = 0.0;
    st->counters = (ForceCounters){0, 0, 0};
}

void stepper_free(Stepper *st)
{
    rough_bed_free(&st->rough_bed);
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

void advance_merge(AdvanceResult *into, AdvanceResult part)
{
    if (into->first_bad < 0) into->first_bad = part.first_bad;
    if (part.max_speed > into->max_speed) into->max_speed = part.max_speed;
    if (part.max_step > into->max_step) into->max_step = part.max_step;
}

double integrator_stability_limit(int integrator)
{
    switch (integrator) {
    case INT_EULER:
    case INT_NSV:
    case INT_VERLET: return 2.0;
    case INT_RK4: return 2.785; /* the root of |1 - h + h^2/2 - h^3/6 + h^4/24| = 1 */
    default: return INFINITY;
    }
}

/* The accuracy hint's fit, error = C (dt/tau)^p in hop heights, per integrator (and nsv with
 * its half term), from the saltation case of bench/work_precision.py: least squares over the
 * points of bench/results/work_precision.csv whose error lies within a decade of 1 % of the
 * hop (work_precision.md, "Accuracy hint", prints the same constants), tau being that scene's
 * stiffest response time as scene_stability gives it. */
typedef struct AccuracyFit {
    double c, order;
} AccuracyFit;
static const AccuracyFit accuracy_fits[5] = {
    [INT_EULER] = {0.7739, 1.08},
    [INT_NSV] = {1.743, 1.008},
    [INT_VERLET] = {0.03458, 0.5355},
    [INT_RK4] = {0.04942, 0.6506},
    [INT_EXPONENTIAL] = {0.0213, 0.3667},
};
static const AccuracyFit accuracy_fit_nsv_half = {2.231, 0.9573};
#define ACCURACY_BOUND 0.01 /* of the hop height */

/* The fastest flow over the heights a grain can reach: the profile sampled from the bed to the
 * lid (or to the surface and the box top, when open), at its table's heights and its depth. */
static double fastest_flow(const Scene *s)
{
    Physics ph;
    physics_init(&ph, s);
    const int profile = ph.law.profile;
    if (profile == PROFILE_STILL) return 0.0;
    const double top = s->top == TOP_WALL ? s->domain_size[2] : fmax(s->domain_size[2], s->depth);
    double u = fabs(fluid_u(&ph.fluid, profile, fmin(top, s->depth)));
    for (int k = 0; k <= 64; k++) u = fmax(u, fabs(fluid_u(&ph.fluid, profile, top * k / 64.0)));
    for (int k = 0; k < s->table_rows; k++)
        if (s->table_z[k] <= top) u = fmax(u, fabs(fluid_u(&ph.fluid, profile, s->table_z[k])));
    return u + turbulence_speed_bound(s);
}

/* The slip speed a grain of diameter d and density rho started with velocity v0 at height z0
 * has at the start (placement=point and list; NULL: anywhere, at any speed up to |v0|), before
 * the initial spread of velocities; u_max: the fastest flow of the box. */
static double start_slip(const Scene *s, const Physics *ph, double u_max, const double *v0,
                         const double *z0)
{
    const double *v = s->initial_velocity;
    const double speed = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (s->with_flow && s->placement != PLACE_LIST) return speed; /* it starts with the flow */
    if (!v0 || !z0) return speed + u_max;
    const double u0 = fluid_u(&ph->fluid, ph->law.profile, *z0);
    return sqrt((v0[0] - u0) * (v0[0] - u0) + v0[1] * v0[1] + v0[2] * v0[2]);
}

/* The stiffest response time of a grain of diameter d and density rho whose slip at the start
 * is `start` (start_slip): the drag's 1/(d a/d v) at the largest slip speed it meets, its
 * initial slip or that of a grain at rest in the fastest flow of the box while it settles (the
 * drag is stiffest at the largest slip for every drag law, so of grains alike the one with the
 * largest start is the stiffest). */
static double stiffest_response_time(const Scene *s, double d, double rho, double u_max,
                                     double start, double *slip)
{
    const double spread = 3.0 * sqrt(3.0) * s->velocity_spread; /* 3 sigma on each component */
    const double w = settling_speed(s, d, rho);
    *slip = fmax(start + spread, sqrt(u_max * u_max + w * w));
    return drag_response_time(s, d, rho, *slip);
}

/* Keeps the stiffer of st and a grain of diameter d, density rho with slip `start`. */
static void stiffer(const Scene *s, Stability *st, double d, double rho, double u_max,
                    double start)
{
    double slip;
    const double tau = stiffest_response_time(s, d, rho, u_max, start, &slip);
    if (st->diameter > 0 && !(tau < st->tau)) return; /* the first grain is always kept */
    st->tau = tau, st->slip = slip, st->diameter = d, st->density = rho;
    st->tau_stokes = drag_response_time(s, d, rho, 0.0);
}

/* The corners of the sizes and densities the scene can draw (fixed values have min = max). */
static void stiffest_drawn(const Scene *s, Stability *st, double u_max, double start)
{
    const Distribution *dd = &s->diameter_dist, *rd = &s->density_dist;
    const double ds[2] = {dd->min, dd->max}, rhos[2] = {rd->min, rd->max};
    for (int a = 0; a < 2; a++)
        for (int b = 0; b < 2; b++) stiffer(s, st, ds[a], rhos[b], u_max, start);
}

/* A listed grain's size and density (0, 0: drawn from the distributions). */
static void listed_kind(const ListedGrain *lg, double *d, double *rho)
{
    const bool given = lg->diameter > 0 && lg->density > 0;
    *d = given ? lg->diameter : 0.0, *rho = given ? lg->density : 0.0;
}

Stability scene_stability(const Scene *s)
{
    Stability st = {.tau = INFINITY, .tau_stokes = INFINITY};
    const double u_max = fastest_flow(s);
    Physics ph;
    physics_init(&ph, s);
    if (s->placement == PLACE_LIST) {
        /* grains alike in a row are taken together, at the largest start among them: the same
         * stiffest grain as one by one, at one drag evaluation per row instead of per grain */
        for (int i = 0; i < s->n_listed;) {
            double d, rho, d_next, rho_next, start = 0.0;
            listed_kind(&s->listed[i], &d, &rho);
            int k = i;
            for (; k < s->n_listed; k++) {
                listed_kind(&s->listed[k], &d_next, &rho_next);
                if (d_next != d || rho_next != rho) break;
                const ListedGrain *lg = &s->listed[k];
                start = fmax(start, start_slip(s, &ph, u_max, lg->velocity, &lg->position[2]));
            }
            if (d > 0) stiffer(s, &st, d, rho, u_max, start);
            else stiffest_drawn(s, &st, u_max, start);
            i = k;
        }
    } else if (s->placement == PLACE_POINT) {
        stiffest_drawn(s, &st, u_max,
                       start_slip(s, &ph, u_max, s->initial_velocity, &s->initial_position[2]));
    } else stiffest_drawn(s, &st, u_max, start_slip(s, &ph, u_max, NULL, NULL));
    st.limit_over_tau = integrator_stability_limit(s->integrator);
    st.limit_dt = st.limit_over_tau * st.tau;
    const AccuracyFit fit = s->integrator == INT_NSV && s->nsv_half_term ? accuracy_fit_nsv_half
                                                                        : accuracy_fits[s->integrator];
    st.error = isfinite(st.tau) ? fit.c * pow(s->dt / st.tau, fit.order) : 0.0;
    st.accurate_dt = isfinite(st.tau) ? st.tau * pow(ACCURACY_BOUND / fit.c, 1.0 / fit.order) : INFINITY;
    return st;
}

double stability_stable_dt(const Stability *st)
{
    const double limit = isfinite(st->limit_dt) ? st->limit_dt : 2.0 * st->tau;
    const double half = 0.5 * limit, unit = pow(10.0, floor(log10(half)) - 1.0);
    return floor(half / unit) * unit;
}

int stability_check(const Scene *s, const Stability *st, Diag *d)
{
    if (s->dt < st->limit_dt || s->allow_unstable) return 0;
    const char *name = choice_name("time.integrator", s->integrator);
    diag_add(d, "time.dt",
             "value %g s is past the stability limit of time.integrator=%s: stable only for dt "
             "below %.4g tau = %.3g s, tau = %.3g s being the stiffest drag response time (d = %g "
             "m, rho_s = %g kg/m^3, slip up to %.3g m/s; Stokes tau %.3g s); allowed below %.3g s "
             "(a stable choice: time.dt <= %.2g s), or time.integrator=exponential (stable at any "
             "dt), or time.allow_unstable=true",
             s->dt, name, st->limit_over_tau, st->limit_dt, st->tau, st->diameter, st->density,
             st->slip, st->tau_stokes, st->limit_dt, stability_stable_dt(st));
    return 1;
}

int stability_warning(const Scene *s, const Stability *st, char *text, size_t size)
{
    const char *name = choice_name("time.integrator", s->integrator);
    if (s->dt >= st->limit_dt) { /* only with time.allow_unstable */
        snprintf(text, size,
                 "time.dt: value %g s is past the stability limit of time.integrator=%s (dt below "
                 "%.4g tau, %.3g s, with tau %.3g s): run anyway as time.allow_unstable=true "
                 "asks; expect a blow-up", s->dt, name, st->limit_over_tau, st->limit_dt, st->tau);
        return 1;
    }
    if (!(st->error > ACCURACY_BOUND)) return 0;
    snprintf(text, size,
             "time.dt: value %g s is stable, but the work-precision data put the error of "
             "time.integrator=%s%s at about %.2g of a hop's height at this dt/tau = %.3g "
             "(tau = %.3g s; bench/results/work_precision.md): within 1 %% below time.dt = %.2g s",
             s->dt, name, s->integrator == INT_NSV && s->nsv_half_term ? " (time.nsv_half_term)" : "",
             st->error, s->dt / st->tau, st->tau, st->accurate_dt);
    return 1;
}
#endif

/* Acceleration from its parts at velocity v. Here and in the integrators the products and
 * sums are fused where the machine can (MUL_ADD): half the operations, each rounded once, the
 * same in vector and scalar code. */
HOT_INLINE void total_accel(const Accel *A, const double v[3], double a[3])
{
    a[0] = MUL_ADD(A->rate, A->ufx - v[0], A->ax);
    a[1] = MUL_ADD(-A->rate, v[1], A->ay);
    a[2] = MUL_ADD(-A->rate, v[2], A->az);
}


/* ... in a flow with the turbulent fluctuations eddy = (u', w') when `turbulent`. */
HOT_INLINE void accel_at(const Physics *ph, const ForceLaw law, const Grains *g, size_t c,
                         const double x[3], const double v[3], const bool turbulent,
                         const double eddy[2], double a[3])
{
    Accel A = turbulent ? forces_eval(ph, law, g, c, x[2], v[0] - eddy[0], v[1], v[2] - eddy[1])
                        : forces_eval(ph, law, g, c, x[2], v[0], v[1], v[2]);
    if (turbulent) turbulence_add(&A, eddy[0], eddy[1]);
    total_accel(&A, v, a);
}

/* sum_{k=0..13} (-h)^k / (k + m)!, m = 1 or 2 */
HOT_INLINE double phi_series(double h, int m)
{
    return poly13(fastmath_inverse_factorial + m, -h);
}

/* phi1(h) = (1 - e^-h)/h and phi2(h) = (e^-h - 1 + h)/h^2: their series below h = 1/2 (where
 * the closed forms cancel), the closed forms above; both are computed and one is selected so
 * that the loop has no branch. Truncation of the series at h = 1/2 is below 5e-17. */
HOT_INLINE double phi1(double h)
{
    double closed = (1.0 - fast_exp(-h)) / (h > 0.5 ? h : 1.0);
    return blend(h > 0.5, closed, phi_series(h, 1));
}
HOT_INLINE double phi2(double h)
{
    double hh = h > 0.5 ? h : 1.0;
    double closed = (h + fast_exp(-h) - 1.0) / (hh * hh);
    return blend(h > 0.5, closed, phi_series(h, 2));
}

/* One exponential step of length tau from (x, v) with the coefficients of A frozen. */
HOT_INLINE void exp_step(const Accel *A, const double x[3], const double v[3], double tau,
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

/* The two-stage integrators (verlet, exponential), split at their second force evaluation so
 * that the loop over grains can take the forces of all grains between the halves: the point
 * (xs, vs) where the second evaluation is taken, from the first (A0) ... */
HOT_INLINE void second_stage_point(const Stepper *st, const int integrator, const Accel *A0,
                                   const double x[3], const double v[3], double xs[3],
                                   double vs[3])
{
    const double dt = st->dt;
    if (integrator == INT_VERLET) {
        double a[3];
        total_accel(A0, v, a);
        for (int k = 0; k < 3; k++) {
            const double vh = v[k] + 0.5 * dt * a[k];
            xs[k] = x[k] + vh * dt;
            vs[k] = v[k] + dt * a[k];
        }
    } else exp_step(A0, x, v, 0.5 * dt, xs, vs);
}

/* ... and the step from both evaluations (A1 taken at that point). */
HOT_INLINE void second_stage_step(const Stepper *st, const int integrator, const Accel *A0,
                                  const Accel *A1, double x[3], double v[3])
{
    const double dt = st->dt;
    if (integrator == INT_VERLET) {
        double a[3], a1[3], vh[3], vp[3];
        total_accel(A0, v, a);
        for (int k = 0; k < 3; k++) {
            vh[k] = v[k] + 0.5 * dt * a[k];
            x[k] += vh[k] * dt;
            vp[k] = v[k] + dt * a[k];
        }
        total_accel(A1, vp, a1);
        for (int k = 0; k < 3; k++) v[k] = vh[k] + 0.5 * dt * a1[k];
    } else exp_step(A1, x, v, dt, x, v);
}

/* One step of the integrator for a grain with force constants in slot c; A0 holds the parts of
 * its acceleration at the start of the step (the first stage of every integrator); rk4's later
 * stages see the turbulent fluctuations eddy when `turbulent`. */
HOT_INLINE void
step_grain(const Stepper *st, const int integrator, const ForceLaw law, const Grains *g, size_t c,
           const Accel *A0, const bool turbulent, const double eddy[2], double x[3], double v[3])
{
    const Physics *ph = &st->physics;
    const double dt = st->dt;
    double a[3];
    switch (integrator) {
    case INT_EULER:
        total_accel(A0, v, a);
        for (int k = 0; k < 3; k++) x[k] = MUL_ADD(v[k], dt, x[k]), v[k] = MUL_ADD(a[k], dt, v[k]);
        break;
    case INT_NSV: {
        total_accel(A0, v, a);
        const double half = st->nsv_half_term * (0.5 * dt * dt); /* no select in the loop */
        for (int k = 0; k < 3; k++) {
            v[k] = MUL_ADD(a[k], dt, v[k]);
            x[k] += MUL_ADD(a[k], half, v[k] * dt);
        }
        break;
    }
    case INT_VERLET:
    case INT_EXPONENTIAL: {
        double xs[3], vs[3];
        second_stage_point(st, integrator, A0, x, v, xs, vs);
        Accel A1 = turbulent
                       ? forces_eval(ph, law, g, c, xs[2], vs[0] - eddy[0], vs[1], vs[2] - eddy[1])
                       : forces_eval(ph, law, g, c, xs[2], vs[0], vs[1], vs[2]);
        if (turbulent) turbulence_add(&A1, eddy[0], eddy[1]);
        second_stage_step(st, integrator, A0, &A1, x, v);
        break;
    }
    case INT_RK4: {
        double k1[3], k2[3], k3[3], k4[3], xs[3], v2[3], v3[3], v4[3];
        total_accel(A0, v, k1);
        for (int k = 0; k < 3; k++) xs[k] = x[k] + 0.5 * dt * v[k], v2[k] = v[k] + 0.5 * dt * k1[k];
        accel_at(ph, law, g, c, xs, v2, turbulent, eddy, k2);
        for (int k = 0; k < 3; k++) xs[k] = x[k] + 0.5 * dt * v2[k], v3[k] = v[k] + 0.5 * dt * k2[k];
        accel_at(ph, law, g, c, xs, v3, turbulent, eddy, k3);
        for (int k = 0; k < 3; k++) xs[k] = x[k] + dt * v3[k], v4[k] = v[k] + dt * k3[k];
        accel_at(ph, law, g, c, xs, v4, turbulent, eddy, k4);
        for (int k = 0; k < 3; k++) {
            x[k] += dt / 6.0 * (v[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
            v[k] += dt / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
        }
        break;
    }
    }
}

enum { BLOCK = 256 };

/* The parts of the acceleration (Accel) of every grain of a block. */
typedef struct BlockAccel {
    double rate[BLOCK], ufx[BLOCK], ax[BLOCK], ay[BLOCK], az[BLOCK];
} BlockAccel;

/* forces.precision=single: the forces' input, the flow and the forces of a block, in single. */
typedef struct BlockSingle {
    float z[BLOCK], vx[BLOCK], vy[BLOCK], vz[BLOCK];
    float u_centre[BLOCK], u_top[BLOCK], u_bottom[BLOCK]; /* u_centre: also the parts' ufx */
    float rate[BLOCK], ax[BLOCK], ay[BLOCK], az[BLOCK];
} BlockSingle;

/* A block's working arrays: the flow and the forces at the start of the step; the state at the
 * start (after the kicks) and which grains need a bed, lid or wrap correction, for the
 * corrections; the new state of integrators that do not write it in place. */
typedef struct Block {
    double x0[BLOCK], y0[BLOCK], z0[BLOCK], vz0[BLOCK];
    double x[BLOCK], y[BLOCK], z[BLOCK], vx[BLOCK], vy[BLOCK], vz[BLOCK]; /* new state */
    double u_top[BLOCK], u_bottom[BLOCK]; /* the flow, m/s (at the centre: BlockAccel.ufx) */
    BlockAccel first, second; /* the forces at the start and at a two-stage integrator's
                                 second point (whose position and velocity sit in z, vx, ...) */
    BlockSingle single;
    double eddy_u[BLOCK], eddy_w[BLOCK]; /* fluid.turbulence: the fluctuations u', w', m/s */
    double eddy_vx[BLOCK], eddy_vz[BLOCK]; /* the velocities less them, the forces' input */
    int64_t flagged[BLOCK]; /* as wide as a double, so that the loop stays vector code */
} Block;

/* The fastest grain and the farthest move, as bit patterns: squares of doubles are
 * non-negative, and with the sign bit cleared (a NaN may carry one) they order like their bits
 * as signed integers, NaN's pattern above infinity's, so one integer maximum finds the fastest
 * grain and any non-finite state at once. Signed integer maxima make vector code of two
 * instructions each on AVX2 (a compare and a blend; unsigned ones take two more), where those
 * of doubles would make none (the compiler keeps the order in which NaNs would be met). */
typedef struct Extremes {
    int64_t speed2, move2; /* m^2/s^2 and m^2 */
} Extremes;

/* The bits of a square (>= 0, or NaN) as a signed integer that orders like it */
HOT_INLINE int64_t square_key(double square)
{
    return (int64_t)(fastmath_double_to_bits(square) & (uint64_t)INT64_MAX);
}

HOT_INLINE void extremes_add(Extremes *e, const double x[3], const double x0[3], const double v[3],
                             double drift_x)
{
    double dx = (x[0] - x0[0]) - drift_x, dy = x[1] - x0[1], dz = x[2] - x0[2];
    const int64_t s = square_key(MUL_ADD(v[2], v[2], MUL_ADD(v[1], v[1], v[0] * v[0])));
    const int64_t d = square_key(MUL_ADD(dz, dz, MUL_ADD(dy, dy, dx * dx)));
    e->speed2 = s > e->speed2 ? s : e->speed2;
    e->move2 = d > e->move2 ? d : e->move2;
}

/* The corrections: bed, lid and periodic wrap for the flagged grains. Their extremes after the
 * corrections are taken too (the integrator pass took them before: the block keeps the larger). */
static void correct_block(const Stepper *st, Grains *g, size_t lo, size_t hi, const Block *b,
                          Extremes *e)
{
    const bool friction = st->bed_friction > 0.0;
    const int64_t *flagged = b->flagged;
    for (size_t i = lo; i < hi; i++) {
        const size_t j = i - lo;
        /* four flags at a time while none is set (most grains): one test, not four */
        if (j % 4 == 0 && i + 4 <= hi &&
            !(flagged[j] | flagged[j + 1] | flagged[j + 2] | flagged[j + 3])) {
            i += 3;
            continue;
        }
        if (!flagged[j]) continue;
        double x[3] = {g->x[i], g->y[i], g->z[i]};
        double v[3] = {g->vx[i], g->vy[i], g->vz[i]};
        double w[3] = {0.0, 0.0, 0.0};
        const double x0[3] = {b->x0[j], b->y0[j], b->z0[j]};
        const size_t c = i & g->constants_mask;
        const double radius = g->radius[c];
        BedFriction fr = {st->bed_friction, st->bed_rolling_friction, 0.0};
        const BedFriction *f = NULL;
        if (friction) { /* m_eff r^2 / I, I = m d^2 / 10 */
            fr.k = 2.5 * (1.0 + st->added_mass_density / g->density[c]);
            f = &fr;
            w[0] = g->wx[i], w[1] = g->wy[i], w[2] = g->wz[i];
        }
        if (st->bed_kind != BED_NONE) /* a rough bed's grains rest on a flat floor */
            bed_flat_contact(b->z0[j], b->vz0[j], x, v, w, st->dt, radius, st->bed_restitution,
                             st->bed_tangential_restitution, f);
        /* an impact on a bed grain comes at some time in the step: half of it on average */
        const double lever = 0.5 * st->dt;
        if (st->bed_kind == BED_LATTICE)
            bed_lattice_contact(x, v, w, radius, st->bed_grain_diameter, st->bed_spacing_x,
                                st->bed_spacing_y, st->bed_restitution, f, lever);
        else if (st->bed_kind == BED_ROUGH)
            bed_rough_contact(&st->rough_bed, x, v, w, radius, st->bed_restitution, f, lever);
        top_wall_contact(x, v, radius, st->top, st->bed_restitution);
        extremes_add(e, x, x0, v, st->drift_x);
        if (st->wrap_x) wrap_periodic(&x[0], &g->image_x[i], st->length_x);
        wrap_periodic(&x[1], &g->image_y[i], st->length_y);
        g->x[i] = x[0], g->y[i] = x[1], g->z[i] = x[2];
        g->vx[i] = v[0], g->vy[i] = v[1], g->vz[i] = v[2];
        if (friction) g->wx[i] = w[0], g->wy[i] = w[1], g->wz[i] = w[2];
    }
}

/* The block's result; only when its extremes pass the limits are the grains looked at one by
 * one for the first bad one. */
static AdvanceResult block_result(const Stepper *st, const Grains *g, size_t lo, size_t hi,
                                  Extremes e)
{
    AdvanceResult res = {-1, sqrt(fastmath_bits_to_double((uint64_t)e.speed2)),
                         sqrt(fastmath_bits_to_double((uint64_t)e.move2))};
    const double max_speed2 = st->max_speed * st->max_speed;
    if (e.speed2 > square_key(max_speed2) || e.move2 >= square_key(INFINITY))
        for (size_t i = lo; i < hi; i++) {
            double speed2 = g->vx[i] * g->vx[i] + g->vy[i] * g->vy[i] + g->vz[i] * g->vz[i];
            /* NaN fails every comparison, so `!(speed2 <= max)` also catches NaN */
            if (!(speed2 <= max_speed2 && isfinite(g->x[i] + g->y[i] + g->z[i]))) {
                res.first_bad = (long)i;
                break;
            }
        }
    return res;
}

/* The forces on the n grains of a block at heights z[j] with velocities (vx, vy, vz)[j], in the
 * law's precision: in single, the heights and velocities are rounded to single first and the
 * forces taken back to double after. ax and ay only where the law gives them (block_accel). */
HOT_INLINE void block_forces(const Stepper *st, const ForceLaw law, const Grains *g, size_t lo,
                             size_t n, const bool alike, const double *z, const double *vx,
                             const double *vy, const double *vz, Block *b, BlockAccel *out)
{
    if (!law.single) {
        forces_of_grains(&st->physics, law, g, lo, n, alike, z, vx, vy, vz, out->ufx, b->u_top,
                         b->u_bottom, out->rate, out->ax, out->ay, out->az);
        return;
    }
    BlockSingle *s = &b->single;
    for (size_t j = 0; j < n; j++)
        s->z[j] = (float)z[j], s->vx[j] = (float)vx[j], s->vy[j] = (float)vy[j], s->vz[j] = (float)vz[j];
    forces_of_grains_single(&st->physics, law, g, lo, n, alike, s->z, s->vx, s->vy, s->vz,
                            s->u_centre, s->u_top, s->u_bottom, s->rate, s->ax, s->ay, s->az);
    const bool has_ax = law_has_ax(law), has_ay = law_has_ay(law);
    for (size_t j = 0; j < n; j++) {
        out->rate[j] = s->rate[j], out->ufx[j] = s->u_centre[j], out->az[j] = s->az[j];
        if (has_ax) out->ax[j] = s->ax[j];
        if (has_ay) out->ay[j] = s->ay[j];
    }
}

/* The smaller of a and b, as one vector instruction (fmin is a libm call unless the compiler
 * may ignore NaN; a NaN state is caught by the checks). */
HOT_INLINE double fmin_fast(double a, double b)
{
    return a < b ? a : b;
}

/* Grain j's acceleration parts; those the law does not give are 0 (forces_of_grains writes
 * none of them) */
HOT_INLINE Accel block_accel(const BlockAccel *a, size_t j, const ForceLaw law)
{
    return (Accel){a->rate[j], a->ufx[j], law_has_ax(law) ? a->ax[j] : 0.0,
                   law_has_ay(law) ? a->ay[j] : 0.0, a->az[j]};
}

/* The forces of a block taken at velocities less the fluctuations (turbulence.h), made those in
 * the fluctuating flow. */
static void block_turbulence_add(BlockAccel *a, const Block *b, size_t n, const ForceLaw law)
{
    for (size_t j = 0; j < n; j++) {
        Accel A = block_accel(a, j, law);
        turbulence_add(&A, b->eddy_u[j], b->eddy_w[j]);
        a->ufx[j] = A.ufx, a->az[j] = A.az;
    }
}

/* The fluid's torque on the n grains of a block over a step dt (spin_relax): their spins
 * (wx, wy, wz)[j] at heights z[j], their constants in spin_rate[j] and radius[j] (in [0] for
 * alike grains). */
HOT_INLINE void block_spin_relax(const Physics *ph, const ForceLaw law, size_t n, const bool alike,
                                 const double *restrict spin_rate, const double *restrict radius,
                                 const double *restrict z, double dt, double *restrict wx,
                                 double *restrict wy, double *restrict wz)
{
    for (size_t j = 0; j < n; j++) {
        const size_t c = alike ? 0 : j;
        double w[3] = {wx[j], wy[j], wz[j]};
        spin_relax(ph, law, spin_rate[c], radius[c], z[j], dt, w);
        wx[j] = w[0], wy[j] = w[1], wz[j] = w[2];
    }
}

/* Advances grains lo..hi-1 (at most BLOCK of them): the flow, the forces, the integrator, the
 * corrections. */
HOT_INLINE AdvanceResult
advance_block(const Stepper *stepper, Grains *grains, size_t lo, size_t hi, const int integrator,
              const ForceLaw law, const bool alike, const bool turbulent)
{
    /* local copies: the compiler then knows that the stores below leave them unchanged */
    const Stepper local_stepper = *stepper, *st = &local_stepper;
    const Grains local_grains = *grains, *g = &local_grains;
    double *restrict X = g->x, *restrict Y = g->y, *restrict Z = g->z;
    double *restrict VX = g->vx, *restrict VY = g->vy, *restrict VZ = g->vz;
    /* grains whose bottom is below the floor (a flat bed), or below the crest of a bed's
     * grains (the lattice's tops, a random bed's highest top), may touch the bed: one
     * comparison in the vector pass, the corrections test the bed grains themselves */
    const double bed_top = st->bed_kind == BED_NONE      ? -INFINITY
                           : st->bed_kind == BED_ROUGH   ? st->rough_bed.crest
                           : st->bed_kind == BED_LATTICE ? st->bed_grain_diameter
                                                         : 0.0;
    const double top = st->top, lx = st->wrap_x ? st->length_x : INFINITY, ly = st->length_y;
    const double left = st->wrap_x ? 0.0 : -INFINITY;
    Block block, *b = &block; /* local, so the compiler sees that its stores touch no table */
    const size_t n = hi - lo;
    /* the forces at the start of the step; for two-stage integrators also the point of the
     * second evaluation and the forces there */
    const double *vx_seen = VX + lo, *vz_seen = VZ + lo;
    if (turbulent) { /* the fluctuations at mid-step, and the velocities the forces see */
        turbulence_sample(&st->turbulence, g->id + lo, n, st->physics.time + 0.5 * st->dt, Z + lo,
                          b->eddy_u, b->eddy_w);
        for (size_t j = 0; j < n; j++)
            b->eddy_vx[j] = VX[lo + j] - b->eddy_u[j], b->eddy_vz[j] = VZ[lo + j] - b->eddy_w[j];
        vx_seen = b->eddy_vx, vz_seen = b->eddy_vz;
    }
    block_forces(st, law, g, lo, n, alike, Z + lo, vx_seen, VY + lo, vz_seen, b, &b->first);
    if (turbulent) block_turbulence_add(&b->first, b, n, law);
    const bool two_stage = integrator == INT_VERLET || integrator == INT_EXPONENTIAL;
    if (two_stage) {
        for (size_t j = 0; j < n; j++) {
            const double x[3] = {X[lo + j], Y[lo + j], Z[lo + j]};
            const double v[3] = {VX[lo + j], VY[lo + j], VZ[lo + j]};
            const Accel A0 = block_accel(&b->first, j, law);
            double xs[3], vs[3];
            second_stage_point(st, integrator, &A0, x, v, xs, vs);
            b->z[j] = xs[2], b->vx[j] = vs[0], b->vy[j] = vs[1], b->vz[j] = vs[2];
            if (turbulent) b->vx[j] -= b->eddy_u[j], b->vz[j] -= b->eddy_w[j];
        }
        block_forces(st, law, g, lo, n, alike, b->z, b->vx, b->vy, b->vz, b, &b->second);
        if (turbulent) block_turbulence_add(&b->second, b, n, law);
    }
    /* the integrator and the checks. One- and two-stage integrators write the new state in
     * place (`ivdep`: the log table is not among the grains' arrays); the compiler makes no
     * vector code of rk4's later stages when the loop also stores into the grains' arrays, so
     * it writes into the block, copied back after */
    const bool in_place = integrator != INT_RK4;
    /* read once: the compiler cannot tell that the stores below leave the radii alone */
    const double radius_alike = g->radius[0];
    Extremes e = {0, 0};
    int64_t any_flagged = 0; /* most blocks have none: their corrections' scan is skipped */
    const double drift_x = st->drift_x;
#pragma GCC ivdep
    for (size_t j = 0; j < n; j++) {
        const size_t c = alike ? 0 : lo + j;
        double x[3] = {X[lo + j], Y[lo + j], Z[lo + j]};
        double v[3] = {VX[lo + j], VY[lo + j], VZ[lo + j]};
        const double x0[3] = {x[0], x[1], x[2]};
        b->x0[j] = x[0], b->y0[j] = x[1], b->z0[j] = x[2], b->vz0[j] = v[2];
        const Accel A0 = block_accel(&b->first, j, law);
        if (two_stage) {
            const Accel A1 = block_accel(&b->second, j, law);
            second_stage_step(st, integrator, &A0, &A1, x, v);
        } else {
            const double eddy[2] = {turbulent ? b->eddy_u[j] : 0.0, turbulent ? b->eddy_w[j] : 0.0};
            step_grain(st, integrator, law, g, c, &A0, turbulent, eddy, x, v);
        }
        extremes_add(&e, x, x0, v, drift_x);
        if (in_place) {
            X[lo + j] = x[0], Y[lo + j] = x[1], Z[lo + j] = x[2];
            VX[lo + j] = v[0], VY[lo + j] = v[1], VZ[lo + j] = v[2];
        } else {
            b->x[j] = x[0], b->y[j] = x[1], b->z[j] = x[2];
            b->vx[j] = v[0], b->vy[j] = v[1], b->vz[j] = v[2];
        }
        /* the nearest of the floor, the lid and the sides of the box, as one minimum (one
         * comparison, not six: a grain exactly at a limit is flagged too, and left alone by
         * the corrections) */
        const double r = alike ? radius_alike : g->radius[c];
        double room = fmin_fast(x[2] - (r + bed_top), top - (x[2] + r));
        room = fmin_fast(room, fmin_fast(x[0] - left, lx - x[0]));
        room = fmin_fast(room, fmin_fast(x[1], ly - x[1]));
        b->flagged[j] = room <= 0.0;
        any_flagged |= b->flagged[j];
    }
    if (!in_place) {
        const size_t bytes = n * sizeof(double);
        memcpy(X + lo, b->x, bytes), memcpy(Y + lo, b->y, bytes), memcpy(Z + lo, b->z, bytes);
        memcpy(VX + lo, b->vx, bytes), memcpy(VY + lo, b->vy, bytes), memcpy(VZ + lo, b->vz, bytes);
    }
    if (any_flagged) correct_block(stepper, grains, lo, hi, b, &e);
    if (law.magnus && st->physics.law.spin_decay) /* the fluid's torque, at the new heights */
        block_spin_relax(&st->physics, law, n, alike, g->spin_rate + (alike ? 0 : lo),
                         g->radius + (alike ? 0 : lo), Z + lo, st->dt, g->wx + lo, g->wy + lo,
                         g->wz + lo);
    return block_result(stepper, grains, lo, hi, e);
}

typedef AdvanceResult (*AdvanceBlock)(const Stepper *, Grains *, size_t, size_t);

/* Any scene: the force law's switches and the integrator read at run time. */
static AdvanceResult advance_any(const Stepper *st, Grains *g, size_t lo, size_t hi)
{
    return advance_block(st, g, lo, hi, st->integrator, st->physics.law, g->constants_mask == 0,
                         st->turbulence.on);
}

#ifndef SEDSIM_ANY_KERNEL_ONLY
/* The sediment scene (log-law flow, Schiller-Naumann drag, shear lift, no Magnus force), one
 * kernel per integrator, per grain population (alike grains read their constants once) and per
 * precision; and with the Magnus force, whose grains each have their own constants. */
#define SEDIMENT_KERNEL(name, integrator, alike, law)                                            \
    static AdvanceResult name(const Stepper *st, Grains *g, size_t lo, size_t hi)                \
    {                                                                                            \
        return advance_block(st, g, lo, hi, integrator, law, alike, false);                     \
    }
#define SEDIMENT_KERNELS(integrator, tag)                                                        \
    SEDIMENT_KERNEL(sediment_##tag##_alike, integrator, true, sediment_law)                      \
    SEDIMENT_KERNEL(sediment_##tag##_mixed, integrator, false, sediment_law)                     \
    SEDIMENT_KERNEL(sediment_##tag##_alike_single, integrator, true, sediment_law_single)        \
    SEDIMENT_KERNEL(sediment_##tag##_mixed_single, integrator, false, sediment_law_single)       \
    SEDIMENT_KERNEL(magnus_##tag, integrator, false, sediment_magnus_law)
SEDIMENT_KERNELS(INT_EULER, euler)
SEDIMENT_KERNELS(INT_NSV, nsv)
SEDIMENT_KERNELS(INT_VERLET, verlet)
SEDIMENT_KERNELS(INT_RK4, rk4)
SEDIMENT_KERNELS(INT_EXPONENTIAL, exponential)

/* [integrator][mixed][single], in the order of enum Integrator */
#define SEDIMENT_ROW(tag)                                                                        \
    {{sediment_##tag##_alike, sediment_##tag##_alike_single},                                    \
     {sediment_##tag##_mixed, sediment_##tag##_mixed_single}}
static const AdvanceBlock sediment_kernels[5][2][2] = {
    SEDIMENT_ROW(euler), SEDIMENT_ROW(nsv), SEDIMENT_ROW(verlet), SEDIMENT_ROW(rk4),
    SEDIMENT_ROW(exponential)};
/* [integrator], in double (the Magnus force in single goes through advance_any: each kernel
 * adds to the build's longest compile) */
static const AdvanceBlock magnus_kernels[5] = {magnus_euler, magnus_nsv, magnus_verlet, magnus_rk4,
                                               magnus_exponential};

static AdvanceBlock choose_kernel(const Stepper *st, const Grains *g)
{
    const ForceLaw *law = &st->physics.law;
    if (st->turbulence.on || st->integrator < INT_EULER || st->integrator > INT_EXPONENTIAL)
        return advance_any;
    if (is_sediment_law(law))
        return sediment_kernels[st->integrator][g->constants_mask != 0][law->single];
    if (is_sediment_magnus_law(law) && !law->single && g->constants_mask != 0)
        return magnus_kernels[st->integrator];
    return advance_any;
}
#else
/* The sanitizer's build (engine/Makefile): every scene through advance_any, the same
 * advance_block with the law's switches read at run time (the sediment kernels are it with
 * them fixed), compiled once where the kernels above compile it twenty times more */
static AdvanceBlock choose_kernel(const Stepper *st, const Grains *g)
{
    return advance_any;
}
#endif

AdvanceResult ADVANCE_GRAINS(Stepper *st, Grains *g, size_t lo, size_t hi)
{
    AdvanceResult res = {-1, 0.0, 0.0};
    const AdvanceBlock advance = choose_kernel(st, g);
    for (size_t start = lo; start < hi; start += BLOCK) {
        size_t end = hi - start > BLOCK ? start + BLOCK : hi;
        advance_merge(&res, advance(st, g, start, end));
    }
    const ForceLaw *law = &st->physics.law;
    const bool fluid = law->profile != PROFILE_STILL;
    uint64_t evals = (uint64_t)(hi - lo) * (uint64_t)integrator_stages(st->integrator);
    st->counters.force_evaluations += evals;
    if (fluid) st->counters.fluid_evaluations += evals;
    if (law->lift) st->counters.lift_evaluations += evals;
    if (fluid && (law->lift || law->magnus))
        st->counters.fluid_evaluations += 2 * evals; /* at the grain's top and bottom */
    return res;
}
