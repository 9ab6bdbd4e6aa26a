/* forces_real.h: the flow at a grain and the force law on it, written once for both precisions.
 *
 * forces.h includes this file twice (it has no include guard on purpose):
 *   REAL = double, REAL_NAME(f) = f          the engine's usual arithmetic
 *   REAL = float,  REAL_NAME(f) = f_single   forces.precision=single: about 7 digits, and twice
 *                                            as many grains per vector operation
 * Every constant is written REAL_OF(...), so that the single version stays in single
 * precision throughout (a double constant would turn the whole expression into double). The
 * grains' and the fluid's constants are stored in double and taken to REAL where they are used;
 * in a loop over alike grains the compiler does that once. */

#ifndef REAL
#error "forces_real.h is included by forces.h with REAL defined"
#endif

#define REAL_OF(x) ((REAL)(x))

/* Streamwise fluid velocity (m/s) at height z (m) above the bed. Zero at and below the bed,
 * held at its surface value above the depth H. */
HOT_INLINE REAL REAL_NAME(fluid_u)(const Fluid *f, int profile, REAL z)
{
    if (profile == PROFILE_TABLE) return (REAL)fluid_table_u(f, (double)z);
    /* a minimum, not a branch: GCC makes vector code of no loop with a branch here on aarch64
     * (and a minimum is one instruction where a blend is two) */
    z = REAL_NAME(fastmath_min)(REAL_OF(f->depth), z);
    switch (profile) {
    case PROFILE_UNIFORM: return REAL_OF(f->speed);
    case PROFILE_LINEAR: return z > 0 ? REAL_OF(f->speed) * z / REAL_OF(f->depth) : REAL_OF(0.0);
    case PROFILE_LOG: { /* taken at z0 or above: defined, with no branch, and 0 below z0,
                           since log_z0 is what fast_log gives at z0 (the selects before a
                           logarithm are a maximum or a blend: a branch there makes its table
                           reads masked gathers, which AVX2 has not) */
        const REAL z0 = REAL_OF(f->z0);
        return REAL_OF(f->ustar_kappa) *
               (REAL_NAME(fast_log)(REAL_NAME(fastmath_max)(z, z0)) - f->REAL_NAME(log_z0));
    }
    case PROFILE_POWER:
        return z > 0 ? (REAL)(f->speed * pow((double)z / f->depth, f->exponent)) : REAL_OF(0.0);
    default: return REAL_OF(0.0);
    }
}

/* The drag laws, as a relaxation rate (1/s) at relative speed |u| (m/s), given as |u|^2 so that
 * the usual law needs no square root below Re = 1000. Cd = 24/Re (1 + 0.15 Re^0.687) is written
 * times Re/24 so that Re = 0 needs no division, Re^0.687 taken from Re^2 (fast_drag_power);
 * above Re = 1000, Cd = 0.44. With unit mass constants (stokes = 3 pi mu d, quad = rho_f A / 2)
 * the same function gives the drag factor F/|u|. Schiller-Naumann in two halves, so that the
 * loop over grains takes the viscous one for all of them as vector code and the rare grains
 * past Re = 1000 after. */
HOT_INLINE int REAL_NAME(drag_viscous)(REAL re2)
{
    return re2 < REAL_OF(1e6);
}

HOT_INLINE REAL REAL_NAME(drag_rate_viscous)(REAL stokes_rate, REAL re_per_speed, REAL speed2)
{
    const REAL re2 = re_per_speed * re_per_speed * speed2;
    return REAL_NAME(fast_drag_power_affine)(re2, REAL_OF(0.15) * stokes_rate, stokes_rate);
}

HOT_INLINE REAL REAL_NAME(drag_rate_newton)(REAL quad_rate, REAL speed2)
{
    return quad_rate * REAL_OF(0.44) * (REAL)sqrt((double)speed2);
}

HOT_INLINE REAL REAL_NAME(drag_rate)(int law, double cd, REAL stokes_rate, REAL quad_rate,
                                     REAL re_per_speed, REAL speed2)
{
    switch (law) {
    case DRAG_STOKES: return stokes_rate;
    case DRAG_CONSTANT: return quad_rate * REAL_OF(cd) * (REAL)sqrt((double)speed2);
    case DRAG_SCHILLER_NAUMANN:
        return REAL_NAME(blend)(REAL_NAME(drag_viscous)(re_per_speed * re_per_speed * speed2),
                                REAL_NAME(drag_rate_viscous)(stokes_rate, re_per_speed, speed2),
                                REAL_NAME(drag_rate_newton)(quad_rate, speed2));
    default: return REAL_OF(0.0);
    }
}

/* The flow a grain feels: at its centre (drag) and at its top and bottom (shear lift, and the
 * fluid's own rotation that the Magnus force takes the spin relative to), m/s. */
typedef struct REAL_NAME(FluidSample) {
    REAL centre, top, bottom;
} REAL_NAME(FluidSample);

/* The parts of a grain's acceleration (see forces.h). */
typedef struct REAL_NAME(Accel) {
    REAL rate;              /* drag relaxation rate, 1/s */
    REAL ufx;               /* fluid velocity at the grain centre, m/s (x) */
    REAL ax, ay, az;        /* all other accelerations, m/s^2 */
} REAL_NAME(Accel);

/* The flow at the top and the bottom of a grain of radius `radius` at height z, into u. */
HOT_INLINE void REAL_NAME(fluid_sample_edges)(const Physics *ph, const ForceLaw law, REAL radius,
                                              REAL z, REAL_NAME(FluidSample) *u)
{
    u->top = REAL_NAME(fluid_u)(&ph->fluid, law.profile, z + radius);
    u->bottom = REAL_NAME(fluid_u)(&ph->fluid, law.profile, z - radius);
}

/* The evaluator in two halves, so that a loop over grains can take the flow of all of them first
 * and the forces after (two smaller loops make better vector code than one large one):
 * fluid_sample reads the flow at height z, forces_from_sample gives the acceleration parts of a
 * grain with force constants in slot c (see grains.h) and velocity (vx, vy, vz). */
HOT_INLINE REAL_NAME(FluidSample) REAL_NAME(fluid_sample)(const Physics *ph, const ForceLaw law,
                                                          const Grains *g, size_t c, REAL z)
{
    REAL_NAME(FluidSample) u = {REAL_OF(0.0), REAL_OF(0.0), REAL_OF(0.0)};
    if (law.profile == PROFILE_STILL) return u;
    u.centre = REAL_NAME(fluid_u)(&ph->fluid, law.profile, z);
    if (law.lift || law.magnus) REAL_NAME(fluid_sample_edges)(ph, law, REAL_OF(g->radius[c]), z, &u);
    return u;
}

/* The flow's own rotation (rad/s, about y) over a grain of radius `radius` in the flow u: half
 * the vorticity du/dz, taken across the grain's diameter. The Magnus force takes the spin
 * relative to it, and the viscous torque turns the grain towards it. */
HOT_INLINE REAL REAL_NAME(fluid_rotation)(REAL_NAME(FluidSample) u, REAL radius)
{
    return REAL_OF(0.25) * (u.top - u.bottom) / radius;
}

/* The squared slip |u - v| (m^2/s^2) of a grain with velocity (vx, vy, vz) in the flow u. */
HOT_INLINE REAL REAL_NAME(slip2)(REAL_NAME(FluidSample) u, REAL vx, REAL vy, REAL vz)
{
    const REAL ux = u.centre - vx;
    return ux * ux + vy * vy + vz * vz;
}

/* The drag relaxation rate (1/s) of a grain in slot c with velocity (vx, vy, vz) in the flow u
 * (and others_from_sample: the other acceleration parts, the rate left at 0): the two halves of
 * forces_from_sample, which the loop over grains takes in two passes. */
HOT_INLINE REAL REAL_NAME(drag_from_sample)(const Physics *ph, const ForceLaw law, const Grains *g,
                                            size_t c, REAL_NAME(FluidSample) u, REAL vx, REAL vy,
                                            REAL vz)
{
    if (law.drag == DRAG_NONE) return REAL_OF(0.0);
    return REAL_NAME(drag_rate)(law.drag, ph->drag_coefficient, REAL_OF(g->stokes_rate[c]),
                                REAL_OF(g->quad_rate[c]), REAL_OF(g->re_per_speed[c]),
                                REAL_NAME(slip2)(u, vx, vy, vz));
}

HOT_INLINE REAL_NAME(Accel)
REAL_NAME(others_from_sample)(const Physics *ph, const ForceLaw law, const Grains *g, size_t c,
                              REAL_NAME(FluidSample) u, REAL vx, REAL vy, REAL vz)
{
    REAL_NAME(Accel) a = {REAL_OF(0.0), u.centre, REAL_OF(0.0), REAL_OF(0.0), REAL_OF(g->body_az[c])};
    if (law.slope) a.ax = REAL_OF(ph->slope_ratio) * a.az;
    if (law.lift) {
        REAL du_top = u.top - vx, du_bot = u.bottom - vx;
        a.az += REAL_OF(g->lift_factor[c]) * (du_top * du_top - du_bot * du_bot);
    }
    if (law.magnus) { /* C (pi/8) rho_f d^3 (omega - omega_f) x (v - u_f) / m_eff */
        REAL k = REAL_OF(g->magnus_factor[c]);
        /* the grain's own spin (with the Magnus force every grain has its own constants' slot,
         * c = i: run.c), relative to the flow's rotation */
        const REAL wx = REAL_OF(g->wx[c]), wz = REAL_OF(g->wz[c]);
        const REAL wy = REAL_OF(g->wy[c]) - REAL_NAME(fluid_rotation)(u, REAL_OF(g->radius[c]));
        REAL rx = vx - u.centre, ry = vy, rz = vz;
        a.ax += k * (wy * rz - wz * ry);
        a.ay += k * (wz * rx - wx * rz);
        a.az += k * (wx * ry - wy * rx);
    }
    return a;
}

HOT_INLINE REAL_NAME(Accel)
REAL_NAME(forces_from_sample)(const Physics *ph, const ForceLaw law, const Grains *g, size_t c,
                              REAL_NAME(FluidSample) u, REAL vx, REAL vy, REAL vz)
{
    REAL_NAME(Accel) a = REAL_NAME(others_from_sample)(ph, law, g, c, u, vx, vy, vz);
    a.rate = REAL_NAME(drag_from_sample)(ph, law, g, c, u, vx, vy, vz);
    return a;
}

/* The whole evaluator: acceleration parts of a grain at height z with velocity (vx, vy, vz). */
HOT_INLINE REAL_NAME(Accel) REAL_NAME(forces_at)(const Physics *ph, const ForceLaw law,
                                                 const Grains *g, size_t c, REAL z, REAL vx,
                                                 REAL vy, REAL vz)
{
    return REAL_NAME(forces_from_sample)(ph, law, g, c, REAL_NAME(fluid_sample)(ph, law, g, c, z),
                                         vx, vy, vz);
}

/* The flow and the forces of the n grains lo..lo+n-1 (force constants in slot lo + j, or in 0
 * for alike grains) at heights z[j] with velocities (vx, vy, vz)[j], into the arrays of their
 * acceleration parts; the flow at their centres, tops and bottoms goes to u_centre (which is
 * also the parts' ufx), u_top and u_bottom. ax and ay are written only where the law gives
 * them (law_has_ax, law_has_ay: else they are 0, and the integrators take them so), so that
 * the usual sediment law stores no zeros. The flow of all grains first, then the drag, then
 * the other forces: three loops, which make better vector code than one large one (a loop
 * that does more runs out of registers). */
HOT_INLINE void REAL_NAME(forces_of_grains)(
    const Physics *ph, const ForceLaw law, const Grains *g, size_t lo, size_t n, const bool alike,
    const REAL *restrict z, const REAL *restrict vx, const REAL *restrict vy,
    const REAL *restrict vz, REAL *restrict u_centre, REAL *restrict u_top,
    REAL *restrict u_bottom, REAL *restrict rate, REAL *restrict ax, REAL *restrict ay,
    REAL *restrict az)
{
    for (size_t j = 0; j < n; j++) {
        REAL_NAME(FluidSample) u = REAL_NAME(fluid_sample)(ph, law, g, alike ? 0 : lo + j, z[j]);
        u_centre[j] = u.centre, u_top[j] = u.top, u_bottom[j] = u.bottom;
    }
    /* the drag: Schiller-Naumann's viscous half for every grain, then the grains past Re = 1000
     * one by one (none, mostly: the pass above only notes whether there are any) */
    const bool sn = law.drag == DRAG_SCHILLER_NAUMANN;
    REAL_BITS newton = 0; /* as wide as a REAL, so that the pass takes as many grains at a time */
    for (size_t j = 0; j < n; j++) {
        const size_t c = alike ? 0 : lo + j;
        const REAL_NAME(FluidSample) u = {u_centre[j], u_top[j], u_bottom[j]};
        const REAL rps = REAL_OF(g->re_per_speed[c]);
        const REAL speed2 = REAL_NAME(slip2)(u, vx[j], vy[j], vz[j]);
        rate[j] = sn ? REAL_NAME(drag_rate_viscous)(REAL_OF(g->stokes_rate[c]), rps, speed2)
                     : REAL_NAME(drag_from_sample)(ph, law, g, c, u, vx[j], vy[j], vz[j]);
        newton |= (REAL_BITS)(sn & !REAL_NAME(drag_viscous)(rps * rps * speed2));
    }
    if (newton)
        for (size_t k = 0; k < n; k++) {
            const size_t c = alike ? 0 : lo + k;
            const REAL_NAME(FluidSample) u = {u_centre[k], u_top[k], u_bottom[k]};
            const REAL rps = REAL_OF(g->re_per_speed[c]);
            const REAL speed2 = REAL_NAME(slip2)(u, vx[k], vy[k], vz[k]);
            if (!REAL_NAME(drag_viscous)(rps * rps * speed2))
                rate[k] = REAL_NAME(drag_rate_newton)(REAL_OF(g->quad_rate[c]), speed2);
        }
    const bool has_ax = law_has_ax(law), has_ay = law_has_ay(law);
    for (size_t j = 0; j < n; j++) {
        const REAL_NAME(FluidSample) u = {u_centre[j], u_top[j], u_bottom[j]};
        REAL_NAME(Accel) A = REAL_NAME(others_from_sample)(ph, law, g, alike ? 0 : lo + j, u,
                                                           vx[j], vy[j], vz[j]);
        if (has_ax) ax[j] = A.ax;
        if (has_ay) ay[j] = A.ay;
        az[j] = A.az;
    }
}

#undef REAL_OF
