#include "fastmath.h"

/* Interval k of [1, 2) spans [1 + k h, 1 + (k + 1) h] with h = 1 / FASTMATH_INTERVALS; the
 * slopes are stored times h so that the Hermite basis works on s in [0, 1). */
void fast_power_init(FastPower *t, double p)
{
    const double h = 1.0 / FASTMATH_INTERVALS;
    t->p = p;
    for (int k = 0; k < FASTMATH_INTERVALS; k++) {
        double m0 = 1.0 + k * h, m1 = m0 + h;
        t->node[k][0] = pow(m0, p);
        t->node[k][1] = pow(m1, p);
        t->node[k][2] = h * p * pow(m0, p - 1.0);
        t->node[k][3] = h * p * pow(m1, p - 1.0);
    }
    for (int e = FASTMATH_EXP_MIN; e <= FASTMATH_EXP_MAX; e++)
        t->scale[e - FASTMATH_EXP_MIN] = exp2(p * e);
}

void fast_log_init(FastLog *t)
{
    const double h = 1.0 / FASTMATH_INTERVALS;
    for (int k = 0; k < FASTMATH_INTERVALS; k++) {
        double m0 = 1.0 + k * h, m1 = m0 + h;
        t->node[k][0] = log(m0);
        t->node[k][1] = log(m1);
        t->node[k][2] = h / m0;
        t->node[k][3] = h / m1;
    }
}

FastPower re_power_0687;
FastLog natural_log;

void fastmath_init(void)
{
    static int done;
    if (done) return;
    fast_power_init(&re_power_0687, 0.687);
    fast_log_init(&natural_log);
    done = 1;
}
