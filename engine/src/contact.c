#include "contact.h"

#include <math.h>
#include <stddef.h>

#define CONTACT_LAW_NAME(value, name, law) name,
const char *const contact_law_names[] = {CONTACT_LAWS(CONTACT_LAW_NAME) NULL};
#undef CONTACT_LAW_NAME

/* The clipped contact from overlap 0 at speed 1 with omega0 = 1: x'' = -x - 2 zeta x'. It ends
 * at the first t > 0 where x + 2 zeta x' = 0 (its duration); the restitution is -x'(t) there. */
static void clipped_contact(double zeta, double *duration, double *restitution)
{
    const double b = zeta;
    if (fabs(b - 1.0) < 1e-9) { /* critical: x = t e^-t, the force ends at t = 2 */
        *duration = 2.0, *restitution = exp(-2.0);
        return;
    }
    if (b < 1.0) { /* x = e^-bt sin(wt) / w */
        const double w = sqrt(1.0 - b * b);
        const double t = (M_PI - atan2(2.0 * b * w, w * w - b * b)) / w;
        *duration = t;
        *restitution = -exp(-b * t) * (cos(w * t) - b / w * sin(w * t));
        return;
    }
    /* overdamped: x = (e^r1t - e^r2t) / (2 s), r1,2 = -b +- s; the force ends where
     * r1^2 e^r1t = r2^2 e^r2t */
    const double s = sqrt(b * b - 1.0), r1 = -b + s, r2 = -b - s;
    const double t = log((b + s) / (b - s)) / s;
    *duration = t;
    *restitution = -(r1 * exp(r1 * t) - r2 * exp(r2 * t)) / (2.0 * s);
}

double soft_restitution(double zeta)
{
    double t, e;
    clipped_contact(zeta, &t, &e);
    return e;
}

double soft_damping_ratio(double e)
{
    if (e >= 1.0) return 0.0;
    double lo = 0.0, hi = 1.0;
    /* e(zeta) falls from 1 towards 0 (about 0.24 / zeta^2 at large zeta) */
    while (soft_restitution(hi) > e && hi < 1e8) lo = hi, hi *= 2.0;
    for (int k = 0; k < 200 && hi - lo > 1e-15 * hi; k++) {
        const double mid = 0.5 * (lo + hi);
        if (soft_restitution(mid) > e) lo = mid;
        else hi = mid;
    }
    return 0.5 * (lo + hi);
}
