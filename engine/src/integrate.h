/* integrate.h: time integrators for the grains' equations of motion, dx/dt = v, dv/dt = a(z, v),
 * and the per-step work around them (bed contact, periodic wrap, blow-up check). */
#ifndef SEDSIM_INTEGRATE_H
#define SEDSIM_INTEGRATE_H

#include <stdbool.h>
#include <stddef.h>

#include "bed.h"
#include "diag.h"
#include "forces.h"
#include "grains.h"
#include "scene.h"
#include "turbulence.h"

typedef struct Stepper {
    Physics physics;
    int integrator;          /* enum Integrator */
    double dt;               /* s */
    bool nsv_half_term;
    int bed_kind;            /* enum BedKind */
    double bed_restitution, bed_tangential_restitution;
    double length_x, length_y; /* periodic box, m */
    bool wrap_x;             /* false in domain mode: grains are wrapped when they migrate */
    double top;              /* m: height of the lid, or INFINITY when open */
    double bed_grain_diameter, bed_spacing_x, bed_spacing_y; /* lattice bed, m */
    RoughBed rough_bed;      /* bed.kind=rough */
    double bed_friction, bed_rolling_friction; /* 0: a frictionless bed */
    double added_mass_density; /* kg/m^3: Cm rho_f with added mass, else 0 */
    double max_speed;        /* m/s */
    Turbulence turbulence;   /* fluid.turbulence */
    double drift_x;          /* m: the streamwise move taken off every grain's move this step
                                (see AdvanceResult.max_step) */
    ForceCounters counters;
} Stepper;

void stepper_init(Stepper *st, const Scene *s);
void stepper_free(Stepper *st);

/* Force evaluations one step of the integrator costs per grain. */
int integrator_stages(int integrator);

/* The largest stable dt / tau of an integrator on the drag relaxation dv/dt = -(v - v_t)/tau,
 * where every step multiplies the velocity error by its amplification factor R(-dt/tau): 2 for
 * euler and nsv (R = 1 - h), 2 for verlet (Heun in v: 1 - h + h^2/2), 2.785 for rk4, INFINITY
 * for exponential (R = e^-h). */
double integrator_stability_limit(int integrator);

/* What the scene's time step does with the stiffest grain it can hold, known before step 1. */
typedef struct Stability {
    double tau;            /* s: the stiffest linearised drag response time 1/(d a/d v) of any
                              grain, at the largest slip speed the scene gives it (INFINITY
                              without drag) */
    double tau_stokes;     /* s: the same grain's response time at zero slip */
    double slip;           /* m/s: the slip speed tau is taken at */
    double diameter, density; /* m, kg/m^3: that grain */
    double limit_over_tau; /* integrator_stability_limit */
    double limit_dt;       /* s: the stable time steps lie below it */
    double error;          /* the work-precision fit's error at this dt, in hop heights */
    double accurate_dt;    /* s: where that fit reaches 1 % of the hop (INFINITY: never) */
} Stability;

/* The stiffest grain of the scene (every grain size and density the scene can draw, every
 * listed grain) and what the integrator and dt make of it. */
Stability scene_stability(const Scene *s);
/* The stable time step the messages suggest: half the limit (half of 2 tau for a method with
 * none), rounded down to two significant digits. */
double stability_stable_dt(const Stability *st);
/* Refuses (a message on time.dt) a dt at or past the integrator's limit, unless
 * time.allow_unstable. Returns the number of messages added. */
int stability_check(const Scene *s, const Stability *st, Diag *d);
/* The accuracy hint: writes a warning ("time.dt: value ...", printed as "warning: time.dt:
 * value ..." beside the "error: ..." lines of diag.h) into `text` and returns 1 when the dt is
 * stable but the
 * work-precision fit puts its error above 1 % of the hop, or when it is past the limit and
 * time.allow_unstable runs it anyway; else returns 0. */
int stability_warning(const Scene *s, const Stability *st, char *text, size_t size);

typedef struct AdvanceResult {
    long first_bad;          /* first grain whose new state is not finite or faster than
                                max_speed (a numerical blow-up), or -1 */
    double max_speed;        /* m/s, fastest grain after the step */
    double max_step;         /* m, farthest any grain moved in this step, less drift_x along x:
                                two grains come closer by at most twice this, whatever drift_x */
} AdvanceResult;

/* Advances grains lo..hi-1 by one time step (their collision kicks already added to their
 * velocities): integrator, bed and lid contacts, periodic wrap. */
AdvanceResult advance_grains(Stepper *st, Grains *g, size_t lo, size_t hi);
/* Merges the result of a later range of grains into `into`. */
void advance_merge(AdvanceResult *into, AdvanceResult part);

#endif
