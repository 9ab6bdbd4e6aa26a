/* forces.h: the force law on one grain, written once and used by every integrator.
 *
 * The acceleration of grain i with velocity v at height z is split as
 *     a = rate (u_f - v) + a_other
 * where rate (1/s) is the drag's relaxation rate (drag force / (m_eff |u_f - v|) times |u|),
 * u_f = (u(z), 0, 0) is the fluid velocity and a_other holds weight, buoyancy, shear lift and
 * the Magnus force.
 * This split lets the exponential integrator solve the drag relaxation exactly; the other
 * integrators just add the two parts. Only the forces a scene switches on are evaluated. */
#ifndef SEDSIM_FORCES_H
#define SEDSIM_FORCES_H

#include <math.h>
#include <stdbool.h>
#include <stdint.h>

#include "fastmath.h"
#include "fluid.h"
#include "grains.h"
#include "scene.h"

/* Which parts of the force law a scene switches on, and in which precision they are computed.
 * The force loop is compiled with these as constants for the usual sediment scene (see
 * integrate.c), and once reading them at run time for every other scene. */
typedef struct ForceLaw {
    int profile;            /* enum FluidProfile; PROFILE_STILL when no force reads the fluid */
    int drag;               /* enum DragLaw */
    bool lift;              /* lift on and the flow sheared */
    bool magnus;            /* Magnus force on */
    bool spin_decay;
    bool single;            /* forces.precision=single: evaluated in single precision */
    bool slope;             /* bed.slope: weight and buoyancy have a part along x */
} ForceLaw;

/* The usual sediment scene's law: log-law flow, Schiller-Naumann drag, shear lift, no Magnus
 * force. The force loop has a compiled copy with these switches as constants (integrate.c). */
static const ForceLaw sediment_law __attribute__((unused)) = {PROFILE_LOG, DRAG_SCHILLER_NAUMANN,
                                                              true, false, false, false, false};
static const ForceLaw sediment_law_single __attribute__((unused)) = {
    PROFILE_LOG, DRAG_SCHILLER_NAUMANN, true, false, false, true, false};
/* The same with the Magnus force (the saltation that bench/saltation.py validates), which has
 * compiled copies too, in double, for grains that each carry their own spin and constants.
 * spin_decay is read at run time (the advance's last pass). */
static const ForceLaw sediment_magnus_law __attribute__((unused)) = {
    PROFILE_LOG, DRAG_SCHILLER_NAUMANN, true, true, true, false, false};

/* Whether the law gives a grain an acceleration along x or y besides the drag (else those
 * parts are 0: forces_of_grains leaves their arrays alone) */
HOT_INLINE bool law_has_ax(const ForceLaw law)
{
    return law.slope || law.magnus;
}
HOT_INLINE bool law_has_ay(const ForceLaw law)
{
    return law.magnus;
}

/* Whether a scene's law has the switches of a compiled law, in either precision (spin decay is
 * read at run time) */
static inline bool law_switches_are(const ForceLaw *law, const ForceLaw *compiled)
{
    return law->profile == compiled->profile && law->drag == compiled->drag &&
           law->lift == compiled->lift && law->magnus == compiled->magnus &&
           law->slope == compiled->slope;
}

static inline bool is_sediment_law(const ForceLaw *law)
{
    return law_switches_are(law, &sediment_law);
}

static inline bool is_sediment_magnus_law(const ForceLaw *law)
{
    return law_switches_are(law, &sediment_magnus_law);
}

typedef struct Physics {
    Fluid fluid;
    ForceLaw law;
    double drag_coefficient;
    double slope_ratio;     /* -tan(bed.slope): x's part of weight and buoyancy over z's */
    double time;            /* s: the start of the step (the turbulent flow is taken at its middle) */
} Physics;

/* Counts of evaluations, so a run can show what it computed (timing.json "counters"). */
typedef struct ForceCounters {
    uint64_t force_evaluations;
    uint64_t fluid_evaluations;
    uint64_t lift_evaluations;
} ForceCounters;

void physics_init(Physics *ph, const Scene *s);
/* Derives the force constants of grains lo..hi-1 from their diameter and density. */
void forces_grain_constants(const Scene *s, Grains *g, size_t lo, size_t hi);
/* Drag force per relative speed, k = F/|u| (N s/m), for a grain of diameter d at speed |u|. */
double drag_factor(const Scene *s, double d, double rel_speed);

/* Terminal settling speed (m/s) of a grain in still fluid under the scene's drag law: the root of
 * net weight = drag, found by bisection. 0 when nothing pulls the grain down. */
double settling_speed(const Scene *s, double d, double rho);
/* Drag response time m_eff / (dF/du) (s) at relative speed u: the stiff time scale an explicit
 * integrator must resolve. At u = 0 it is the Stokes time (rho_s + Cm rho_f) d^2 / (18 mu). */
double drag_response_time(const Scene *s, double d, double rho, double speed);

/* The flow, the drag laws and the evaluator, in double (fluid_u, drag_rate, FluidSample, Accel,
 * fluid_sample, forces_from_sample, forces_at, forces_of_grains) and in single precision (the same names ending in _single,
 * for forces.precision=single): forces_real.h, written once for both. */
#define REAL double
#define REAL_BITS uint64_t
#define REAL_NAME(name) name
#include "forces_real.h"
#undef REAL
#undef REAL_BITS
#undef REAL_NAME
#define REAL float
#define REAL_BITS uint32_t
#define REAL_NAME(name) name##_single
#include "forces_real.h"
#undef REAL
#undef REAL_BITS
#undef REAL_NAME

/* The fluid's viscous torque -pi mu d^3 (omega - omega_f) on a grain (spin relaxation rate
 * spin_rate, 1/s; radius, m; at height z) over a step dt: its spin w relative to the flow's own
 * rotation omega_f (fluid_rotation, about y, at its height) multiplied by exp(-spin_rate dt)
 * (forces.spin_decay with the Magnus force; the advance's last pass, integrate.c). */
HOT_INLINE void spin_relax(const Physics *ph, const ForceLaw law, double spin_rate, double radius,
                           double z, double dt, double w[3])
{
    const double keep = fast_exp(-spin_rate * dt);
    FluidSample u = {0.0, 0.0, 0.0};
    fluid_sample_edges(ph, law, radius, z, &u);
    const double turning = fluid_rotation(u, radius);
    w[0] *= keep, w[2] *= keep;
    w[1] = turning + (w[1] - turning) * keep;
}

/* The whole evaluator in the law's precision: acceleration parts of a grain at height z with
 * velocity (vx, vy, vz). */
HOT_INLINE Accel forces_eval(const Physics *ph, const ForceLaw law, const Grains *g, size_t c,
                             double z, double vx, double vy, double vz)
{
    if (!law.single) return forces_at(ph, law, g, c, z, vx, vy, vz);
    const Accel_single a = forces_at_single(ph, law, g, c, (float)z, (float)vx, (float)vy, (float)vz);
    return (Accel){a.rate, a.ufx, a.ax, a.ay, a.az};
}

#endif
