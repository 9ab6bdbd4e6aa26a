#include "forces.h"

void physics_init(Physics *ph, const Scene *s)
{
    fluid_init(&ph->fluid, s);
    ph->law.drag = s->drag;
    ph->drag_coefficient = s->drag_coefficient;
    bool flowing = s->profile != PROFILE_STILL &&
                   !(s->profile != PROFILE_LOG && s->profile != PROFILE_TABLE && s->velocity == 0.0) &&
                   !(s->profile == PROFILE_LOG && s->shear_velocity == 0.0);
    bool sheared = flowing && s->profile != PROFILE_UNIFORM;
    ph->law.lift = s->lift && sheared && s->fluid_density > 0 && s->lift_coefficient > 0;
    ph->law.magnus = s->magnus && s->fluid_density > 0 && s->magnus_coefficient > 0;
    ph->law.spin_decay = s->spin_decay;
    ph->law.single = s->force_precision == PRECISION_SINGLE;
    ph->law.slope = s->bed_slope != 0.0 && s->gravity > 0.0;
    ph->slope_ratio = -tan(s->bed_slope * M_PI / 180.0);
    ph->time = 0.0;
    bool need_fluid = flowing && (ph->law.drag != DRAG_NONE || ph->law.lift || ph->law.magnus);
    ph->law.profile = need_fluid ? s->profile : PROFILE_STILL;
    ph->fluid.profile = ph->law.profile;
}

void forces_grain_constants(const Scene *s, Grains *g, size_t lo, size_t hi)
{
    const double rho_f = s->fluid_density, mu = s->viscosity;
    for (size_t i = lo; i < hi; i++) {
        double d = g->diameter[i];
        double volume = M_PI / 6.0 * d * d * d;
        double area = M_PI / 4.0 * d * d;
        double mass = g->density[i] * volume;
        double m_eff = mass + (s->added_mass ? s->added_mass_coefficient * rho_f * volume : 0.0);
        g->radius[i] = 0.5 * d;
        g->mass[i] = mass;
        g->stokes_rate[i] = 3.0 * M_PI * mu * d / m_eff;
        g->quad_rate[i] = 0.5 * rho_f * area / m_eff;
        g->re_per_speed[i] = rho_f * d / mu;
        g->lift_factor[i] = 0.5 * s->lift_coefficient * rho_f * area / m_eff;
        double weight = mass * s->gravity;
        double buoyancy = s->buoyancy ? rho_f * volume * s->gravity : 0.0;
        /* along the bed's normal; others_from_sample adds the part along x on a slope */
        g->body_az[i] = (buoyancy - weight) / m_eff * cos(s->bed_slope * M_PI / 180.0);
        g->magnus_factor[i] = s->magnus_coefficient * M_PI / 8.0 * rho_f * d * d * d / m_eff;
        /* Stokes torque -pi mu d^3 omega on inertia m d^2 / 10 */
        g->spin_rate[i] = 10.0 * M_PI * mu * d / mass;
    }
}

double drag_factor(const Scene *s, double d, double rel_speed)
{
    return drag_rate(s->drag, s->drag_coefficient, 3.0 * M_PI * s->viscosity * d,
                     0.5 * s->fluid_density * M_PI / 4.0 * d * d,
                     s->fluid_density * d / s->viscosity, rel_speed * rel_speed);
}

/* Inertia of a grain, with its added mass when that is on. */
static double effective_mass(const Scene *s, double d, double rho)
{
    double volume = M_PI / 6.0 * d * d * d;
    return (rho + (s->added_mass ? s->added_mass_coefficient * s->fluid_density : 0.0)) * volume;
}

double settling_speed(const Scene *s, double d, double rho)
{
    double volume = M_PI / 6.0 * d * d * d;
    double net_weight = (rho - (s->buoyancy ? s->fluid_density : 0.0)) * volume * s->gravity;
    if (net_weight <= 0.0 || s->drag == DRAG_NONE) return 0.0;
    double lo = 0.0, hi = 1.0;
    while (drag_factor(s, d, hi) * hi < net_weight && hi < 1e6) hi *= 2.0;
    for (int it = 0; it < 200; it++) {
        double mid = 0.5 * (lo + hi);
        if (drag_factor(s, d, mid) * mid < net_weight) lo = mid;
        else hi = mid;
    }
    return 0.5 * (lo + hi);
}

double drag_response_time(const Scene *s, double d, double rho, double speed)
{
    if (s->drag == DRAG_NONE) return INFINITY;
    double h = speed > 0.0 ? 1e-6 * speed : 1e-12;
    double lo = speed - h > 0.0 ? speed - h : 0.0, hi = speed + h;
    double slope = (drag_factor(s, d, hi) * hi - drag_factor(s, d, lo) * lo) / (hi - lo);
    return effective_mass(s, d, rho) / slope;
}
