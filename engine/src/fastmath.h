/* fastmath.h: x^p and ln x for the force loop, from tables with cubic Hermite interpolation.
 *
 * Schiller-Naumann drag needs Re^0.687 and the log law ln(z/z0) (three times with lift) for
 * every grain at every stage: with libm's pow and log they were a third of a step. Writing
 * x = m 2^e with m in [1, 2), x^p = m^p (2^p)^e and ln x = ln m + e ln 2, where m^p and ln m
 * come from 512-interval cubic Hermite tables (values and slopes exact at the nodes, so the
 * error is below h^4 max|f''''| / 384: 3e-14 relative for x^p, 3e-13 absolute for ln m) and
 * (2^p)^e from a table over e. Zero, subnormal, infinite and NaN arguments go to libm. */
#ifndef SEDSIM_FASTMATH_H
#define SEDSIM_FASTMATH_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#define FASTMATH_BITS 9
#define FASTMATH_INTERVALS (1 << FASTMATH_BITS)
#define FASTMATH_EXP_MIN (-1022)
#define FASTMATH_EXP_MAX 1023

typedef struct FastPower {
    double p;
    double node[FASTMATH_INTERVALS][4]; /* f(m0), f(m1), h f'(m0), h f'(m1) per interval */
    double scale[FASTMATH_EXP_MAX - FASTMATH_EXP_MIN + 1]; /* (2^p)^e */
} FastPower;

typedef struct FastLog {
    double node[FASTMATH_INTERVALS][4];
} FastLog;

void fast_power_init(FastPower *t, double p);
void fast_log_init(FastLog *t);

/* The tables the force law uses: Re^0.687 (Schiller-Naumann) and ln (the log law). Filled by
 * fastmath_init() (idempotent) before the first force evaluation; read-only afterwards. */
extern FastPower re_power_0687;
extern FastLog natural_log;
void fastmath_init(void);

/* Splits a positive normal x into m in [1, 2) (its interval k and position s in [0, 1)) and e. */
static inline int fastmath_split(double x, int *k, double *s, int *e)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    int biased = (int)(bits >> 52) & 0x7ff;
    if (biased == 0 || biased == 0x7ff) return 0;
    uint64_t mantissa = bits & 0xfffffffffffffull;
    *e = biased - 1023;
    *k = (int)(mantissa >> (52 - FASTMATH_BITS));
    *s = (double)(mantissa & ((1ull << (52 - FASTMATH_BITS)) - 1)) * 0x1p-43;
    return 1;
}

static inline double hermite(const double n[4], double s)
{
    double s2 = s * s, s3 = s2 * s;
    return n[0] * (2 * s3 - 3 * s2 + 1) + n[1] * (3 * s2 - 2 * s3) + n[2] * (s3 - 2 * s2 + s) +
           n[3] * (s3 - s2);
}

static inline double fast_power(const FastPower *t, double x)
{
    int k, e;
    double s;
    if (x <= 0.0 || !fastmath_split(x, &k, &s, &e)) return pow(x, t->p);
    return hermite(t->node[k], s) * t->scale[e - FASTMATH_EXP_MIN];
}

static inline double fast_log(const FastLog *t, double x)
{
    int k, e;
    double s;
    if (x <= 0.0 || !fastmath_split(x, &k, &s, &e)) return log(x);
    return hermite(t->node[k], s) + (double)e * M_LN2;
}

#endif
