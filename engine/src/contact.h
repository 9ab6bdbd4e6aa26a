/* contact.h: the contact laws between two grains, each a small evaluator written once; the
 * loops around them (which pairs, in what order) are in collide.c.
 *
 * Conventions: a pair is always worked out lower id first ("lo", "hi"); n is the unit normal
 * from lo to hi; u is the velocity of lo's surface relative to hi's at the contact point,
 * v_lo - v_hi + (r_lo w_lo + r_hi w_hi) x n, so that u . n > 0 means approaching. Impulses and
 * forces are those on hi (lo gets the opposite). Grains are solid spheres, I = m d^2 / 10. */
#ifndef SEDSIM_CONTACT_H
#define SEDSIM_CONTACT_H

#include <math.h>
#include <stdbool.h>

/* The contact laws between grains: X(enum value, the name collisions.model takes, evaluator).
 * The list gives enum CollisionModel, contact_law_names (the parameter table's choices) and
 * collide.c's dispatch to the evaluator <evaluator>_pair. A new law is a line here and its
 * evaluator in collide.c (the impulse or force itself below). */
#define CONTACT_LAWS(X)                                                                          \
    X(COLLIDE_NONE, "none", none)                                                                \
    X(COLLIDE_HARD, "hard-sphere", hard)                                                         \
    X(COLLIDE_SOFT, "soft", soft)

#define CONTACT_LAW_ENUM(value, name, law) value,
enum CollisionModel { CONTACT_LAWS(CONTACT_LAW_ENUM) };
#undef CONTACT_LAW_ENUM
/* the names, in enum order and NULL-terminated */
extern const char *const contact_law_names[];

typedef struct ContactLaw {
    double restitution;            /* normal e */
    double friction;               /* Coulomb mu; 0: frictionless (no torque, no spin) */
    double tangential_restitution; /* Walton's beta0 for a sticking hard-sphere impact */
    double stiffness;              /* N/m, soft: normal spring kn */
    double tangential_stiffness;   /* N/m, soft: tangential spring kt */
    double damping_ratio;          /* zeta: the normal dashpot is 2 zeta sqrt(kn m_eff) */
    double tangential_damping;     /* soft: the tangential dashpot's rate over the normal one's */
    double dt;                     /* s */
} ContactLaw;

/* u of a pair (see contact.h): lo's surface velocity relative to hi's at the contact point. */
static inline void contact_velocity(const ContactLaw *law, const double n[3], const double vlo[3],
                                    const double vhi[3], const double wlo[3], const double whi[3],
                                    double rlo, double rhi, double u[3])
{
    for (int d = 0; d < 3; d++) u[d] = vlo[d] - vhi[d];
    if (law->friction > 0.0) {
        const double s[3] = {rlo * wlo[0] + rhi * whi[0], rlo * wlo[1] + rhi * whi[1],
                             rlo * wlo[2] + rhi * whi[2]};
        u[0] += s[1] * n[2] - s[2] * n[1];
        u[1] += s[2] * n[0] - s[0] * n[2];
        u[2] += s[0] * n[1] - s[1] * n[0];
    }
}

/* Walton's impulse for a hard-sphere contact: normal restitution e, and with friction a
 * tangential impulse that reverses the contact point's sliding to -beta0 of it (sticking) or,
 * if that needs more than mu times the normal impulse, mu times it (sliding). For solid
 * spheres the tangential response mass is 2/7 of the reduced mass, and the normal and
 * tangential parts act on independent velocities, so that neither adds energy when e <= 1 and
 * beta0 <= 1. Returns false when the pair does not approach (u . n <= 0); else the normal
 * impulse *jn (N s, along n on hi), the tangential *jt (N s, along t on hi) and t, the unit
 * tangent along which lo slides on hi (jt = 0 without friction). */
static inline bool hard_impulse(const ContactLaw *law, const double n[3], const double u[3],
                                double m_eff, double *jn, double *jt, double t[3])
{
    const double un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2];
    if (!(un > 0.0)) return false;
    *jn = (1.0 + law->restitution) * m_eff * un;
    *jt = 0.0;
    t[0] = t[1] = t[2] = 0.0;
    if (law->friction > 0.0) {
        double ut[3] = {u[0] - un * n[0], u[1] - un * n[1], u[2] - un * n[2]};
        const double slide = sqrt(ut[0] * ut[0] + ut[1] * ut[1] + ut[2] * ut[2]);
        if (slide > 0.0) {
            const double stick = (1.0 + law->tangential_restitution) * (2.0 / 7.0) * m_eff * slide;
            const double limit = law->friction * *jn;
            *jt = stick < limit ? stick : limit;
            for (int d = 0; d < 3; d++) t[d] = ut[d] / slide;
        }
    }
    return true;
}

/* A grain's change of v and w from impulse jn n + jt t on it (sign +1, the pair's hi) or its
 * opposite (sign -1, lo): dv = J / m, dw = -r n x J / I, with I = 2/5 m r^2. */
static inline void impulse_response(double sign, double mass, double radius, const double n[3],
                                    double jn, double jt, const double t[3], double dv[3],
                                    double dw[3])
{
    const double kn = sign / mass * jn;
    for (int d = 0; d < 3; d++) dv[d] = kn * n[d];
    if (jt == 0.0) {
        dw[0] = dw[1] = dw[2] = 0.0;
        return;
    }
    const double kt = sign / mass * jt, spin = -2.5 * jt / (mass * radius);
    for (int d = 0; d < 3; d++) dv[d] += kt * t[d];
    dw[0] = spin * (n[1] * t[2] - n[2] * t[1]);
    dw[1] = spin * (n[2] * t[0] - n[0] * t[2]);
    dw[2] = spin * (n[0] * t[1] - n[1] * t[0]);
}

/* A soft contact's force on hi over a step (as impulses, N s): the normal spring-dashpot
 * kn x + 2 zeta sqrt(kn m_eff) u_n, clipped at zero, and with friction the tangential spring
 * of LAMMPS gran/hooke/history: `shear` (m, the spring's stretch, lower id first; 0 at a new
 * contact) grows by u_t dt and is turned into the tangent plane, the force -(kt shear +
 * m_eff gamma_t u_t) on lo is capped at mu times the normal force, the stretch cut back to
 * match (gamma_t = tangential_damping gamma_n, gamma_n = 2 zeta sqrt(kn / m_eff)). Returns
 * false when nothing acts. */
static inline bool soft_impulse(const ContactLaw *law, const double n[3], const double u[3],
                                double overlap, double m_eff, double shear[3], double *jn,
                                double *jt, double t[3])
{
    const double un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2];
    const double normal = law->stiffness * overlap +
                          2.0 * law->damping_ratio * sqrt(law->stiffness * m_eff) * un;
    *jn = normal > 0.0 ? normal * law->dt : 0.0;
    *jt = 0.0;
    t[0] = t[1] = t[2] = 0.0;
    if (!(law->friction > 0.0)) return normal > 0.0;
    const double ut[3] = {u[0] - un * n[0], u[1] - un * n[1], u[2] - un * n[2]};
    for (int d = 0; d < 3; d++) shear[d] += ut[d] * law->dt;
    const double stretch = sqrt(shear[0] * shear[0] + shear[1] * shear[1] + shear[2] * shear[2]);
    const double sn = shear[0] * n[0] + shear[1] * n[1] + shear[2] * n[2];
    for (int d = 0; d < 3; d++) shear[d] -= sn * n[d];
    const double kt = law->tangential_stiffness;
    const double damp = law->tangential_damping * 2.0 * law->damping_ratio *
                        sqrt(law->stiffness * m_eff); /* m_eff gamma_t */
    double fs[3]; /* on lo */
    for (int d = 0; d < 3; d++) fs[d] = -(kt * shear[d] + damp * ut[d]);
    double size = sqrt(fs[0] * fs[0] + fs[1] * fs[1] + fs[2] * fs[2]);
    const double cap = law->friction * (normal > 0.0 ? normal : 0.0);
    if (size > cap) {
        if (stretch != 0.0) {
            const double scale = cap / size;
            for (int d = 0; d < 3; d++) {
                shear[d] = scale * (shear[d] + damp * ut[d] / kt) - damp * ut[d] / kt;
                fs[d] *= scale;
            }
            size = cap;
        } else size = 0.0;
    }
    if (size > 0.0) {
        *jt = size * law->dt;
        for (int d = 0; d < 3; d++) t[d] = -fs[d] / size; /* the force on hi is -fs */
    }
    return normal > 0.0 || size > 0.0;
}

/* The damping ratio zeta of a linear spring-dashpot whose force is clipped at zero (no
 * attraction: the contact ends when k x + c x' reaches 0, before the overlap does) that gives
 * the restitution e (0 < e <= 1); the closed forms of Schwager and Poeschel (2007, Phys. Rev.
 * E 75, 051304) for e(zeta), inverted by bisection. */
double soft_damping_ratio(double e);
/* Its restitution: the closed forms themselves. */
double soft_restitution(double zeta);

#endif
