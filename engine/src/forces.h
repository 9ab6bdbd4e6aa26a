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

/* Which parts of the force law a scene switches on. The force loop is compiled once with these
 * as constants for the usual sediment scene (see integrate.c), and once reading them at run
 * time for every other scene. */
typedef struct ForceLaw {
    int profile;            /* enum FluidProfile; PROFILE_STILL when no force reads the fluid */
    int drag;               /* enum DragLaw */
    bool lift;              /* lift on and the flow sheared */
    bool magnus;            /* Magnus force on */
    bool spin_decay;
} ForceLaw;

/* The usual sediment scene's law: log-law flow, Schiller-Naumann drag, shear lift, no Magnus
 * force. The force loop has a compiled copy with these switches as constants (integrate.c). */
static const ForceLaw sediment_law __attribute__((unused)) = {PROFILE_LOG, DRAG_SCHILLER_NAUMANN,
                                                              true, false, false};

/* Whether a scene's law is the sediment law (spin decay only matters with the Magnus force). */
static inline bool is_sediment_law(const ForceLaw *law)
{
    return law->profile == sediment_law.profile && law->drag == sediment_law.drag &&
           law->lift == sediment_law.lift && law->magnus == sediment_law.magnus;
}

typedef struct Physics {
    Fluid fluid;
    ForceLaw law;
    double drag_coefficient;
    double spin[3];         /* rad/s at t = 0 */
    double time;            /* s: the time the spin is taken at (start of the step) */
} Physics;

/* Counts of evaluations, so a run can show what it computed (timing.json "counters"). */
typedef struct ForceCounters {
    uint64_t force_evaluations;
    uint64_t fluid_evaluations;
    uint64_t lift_evaluations;
} ForceCounters;

typedef struct Accel {
    double rate;            /* drag relaxation rate, 1/s */
    double ufx;             /* fluid velocity at the grain centre, m/s (x) */
    double ax, ay, az;      /* all other accelerations, m/s^2 */
} Accel;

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

/* The drag laws, as a relaxation rate (1/s) at relative speed |u| (m/s), given as |u|^2 so that
 * the usual law needs no square root (it costs as much as a tenth of the force loop). Cd = 24/Re
 * (1 + 0.15 Re^0.687) is written times Re/24 so that Re = 0 needs no division; Re^0.687 comes
 * from ln Re^2, and above Re = 1000, where Cd = 0.44, the same exp gives Re itself. With unit
 * mass constants (stokes = 3 pi mu d, quad = rho_f A / 2) the same function gives the drag
 * factor F/|u|. */
HOT_INLINE double drag_rate(int law, double cd, double stokes_rate, double quad_rate,
                            double re_per_speed, double speed2)
{
    switch (law) {
    case DRAG_STOKES: return stokes_rate;
    case DRAG_CONSTANT: return quad_rate * cd * sqrt(speed2);
    case DRAG_SCHILLER_NAUMANN: {
        const double re2 = re_per_speed * re_per_speed * speed2;
        const int viscous = re2 < 1e6;
        const double ln_re = 0.5 * fast_log(re2 >= DBL_MIN ? re2 : 1.0);
        double power = fast_exp(blend(viscous, 0.687, 1.0) * ln_re); /* Re^0.687, or Re */
        power = blend(re2 >= DBL_MIN, power, 0.0);
        return blend(viscous, stokes_rate * (1.0 + 0.15 * power),
                     quad_rate * 0.44 * power * (1.0 / re_per_speed));
    }
    default: return 0.0;
    }
}

/* The flow a grain feels: at its centre (drag) and at its top and bottom (shear lift, and the
 * fluid's own rotation that the Magnus force takes the spin relative to), m/s. */
typedef struct FluidSample {
    double centre, top, bottom;
} FluidSample;

/* The evaluator in two halves, so that a loop over grains can take the flow of all of them first
 * and the forces after (two smaller loops make better vector code than one large one):
 * fluid_sample reads the flow at height z, forces_from_sample gives the acceleration parts of a
 * grain with force constants in slot c (see grains.h) and velocity (vx, vy, vz). */
HOT_INLINE FluidSample fluid_sample(const Physics *ph, const ForceLaw law, const Grains *g,
                                    size_t c, double z)
{
    FluidSample u = {0.0, 0.0, 0.0};
    if (law.profile == PROFILE_STILL) return u;
    u.centre = fluid_u(&ph->fluid, law.profile, z);
    if (law.lift || law.magnus) {
        u.top = fluid_u(&ph->fluid, law.profile, z + g->radius[c]);
        u.bottom = fluid_u(&ph->fluid, law.profile, z - g->radius[c]);
    }
    return u;
}

HOT_INLINE Accel forces_from_sample(const Physics *ph, const ForceLaw law, const Grains *g,
                                    size_t c, FluidSample u, double vx, double vy, double vz)
{
    Accel a = {0.0, u.centre, 0.0, 0.0, g->body_az[c]};
    if (law.drag != DRAG_NONE) {
        double ux = u.centre - vx;
        a.rate = drag_rate(law.drag, ph->drag_coefficient, g->stokes_rate[c], g->quad_rate[c],
                           g->re_per_speed[c], ux * ux + vy * vy + vz * vz);
    }
    if (law.lift) {
        double du_top = u.top - vx, du_bot = u.bottom - vx;
        a.az += g->lift_factor[c] * (du_top * du_top - du_bot * du_bot);
    }
    if (law.magnus) { /* C (pi/8) rho_f d^3 (omega - omega_f) x (v - u_f) / m_eff */
        double decay = law.spin_decay ? fast_exp(-g->spin_rate[c] * ph->time) : 1.0;
        double k = g->magnus_factor[c];
        double wx = ph->spin[0] * decay, wz = ph->spin[2] * decay;
        double wy = ph->spin[1] * decay - 0.25 * (u.top - u.bottom) / g->radius[c];
        double rx = vx - u.centre, ry = vy, rz = vz;
        a.ax += k * (wy * rz - wz * ry);
        a.ay += k * (wz * rx - wx * rz);
        a.az += k * (wx * ry - wy * rx);
    }
    return a;
}

/* The whole evaluator: acceleration parts of a grain at height z with velocity (vx, vy, vz). */
HOT_INLINE Accel forces_eval(const Physics *ph, const ForceLaw law, const Grains *g, size_t c,
                             double z, double vx, double vy, double vz)
{
    return forces_from_sample(ph, law, g, c, fluid_sample(ph, law, g, c, z), vx, vy, vz);
}

#endif
