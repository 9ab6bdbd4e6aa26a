/* fastmath.h: ln x, e^y and x^p for the force loop, written so that the compiler can turn a
 * loop over grains into vector code (no branches, no calls, small tables).
 *
 * Schiller-Naumann drag needs Re^0.687 and the log law ln(z/z0) (three times with lift) for
 * every grain at every stage: with libm's pow and log they were a third of a step, and libm
 * calls keep a loop scalar. Here
 *   ln x: x = m 2^e with m in [1, 2); x = c 2^e (1 + r) with c 2^e the nearest to x of the
 *         centres 1, 1 + 1/512, ..., 2 of each binade (x's bits rounded: c = 2 is the next
 *         binade's 1), so |r| <= 1/1024 and ln(1 + r) is a degree-4 polynomial (truncation
 *         below 2e-16); ln x = e ln 2 + ln c + ln(1 + r). ln c is read from a table, c 2^e
 *         divided out of x: on AVX2 a table read is four scalar loads behind four moves of the
 *         index out of the vector register, where a division is one instruction
 *         (bench/results/engine_notes.md, "The force loop on AVX2").
 *                                              error ~2e-15 absolute (+ 3e-17 |ln x|)
 *   e^y:  y = (64 n + j) ln 2 / 64 + r with |r| <= ln 2 / 128; e^r from its Taylor series to
 *         r^5 (truncation 4e-17), times 2^(j/64) from a table, times 2^n built in the
 *         exponent bits.                                             error ~3e-16 relative
 *   x^p = e^(p ln x).                                                error ~2e-15 relative
 * Vector and scalar code run the same operations (fused multiply-adds are spelled out, never
 * left to the compiler), so a grain's result does not depend on where it sits in an array.
 * Domains: fast_log for normal positive x below 2^1023 (where 1/(c 2^e) is normal; others give an
 * unspecified value, callers guard), fast_exp clamps y to [-708, 709], fast_power gives 0 for x < DBL_MIN. */
#ifndef SEDSIM_FASTMATH_H
#define SEDSIM_FASTMATH_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* Functions of the force loop: always inlined, so that the loop stays one piece of vector code */
#define HOT_INLINE static inline __attribute__((always_inline))

/* a * b + c, rounded once where the machine has fused multiply-add (double and single) */
#if defined(__FMA__) || defined(__AVX512F__)
#define MUL_ADD(a, b, c) __builtin_fma((a), (b), (c))
#define MUL_ADD_SINGLE(a, b, c) __builtin_fmaf((a), (b), (c))
#else
#define MUL_ADD(a, b, c) ((a) * (b) + (c))
#define MUL_ADD_SINGLE(a, b, c) ((a) * (b) + (c))
#endif

/* ln c for the centre c of each interval of [1, 2), 2^(j/64) and the drag power's scales (const
 * tables, defined once in fastmath_table.c), and the drag power's polynomial */
#include "fastmath_table.h"

/* A number's bits as an unsigned integer of its width, and back:
 * fastmath_double_to_bits, fastmath_bits_to_double, fastmath_float_to_bits, ... */
#define FASTMATH_BIT_CASTS(real, bits)                                                           \
    HOT_INLINE real fastmath_bits_to_##real(bits u)                                               \
    {                                                                                            \
        real r;                                                                                  \
        memcpy(&r, &u, sizeof r);                                                                \
        return r;                                                                                \
    }                                                                                            \
    HOT_INLINE bits fastmath_##real##_to_bits(real r)                                             \
    {                                                                                            \
        bits u;                                                                                  \
        memcpy(&u, &r, sizeof u);                                                                \
        return u;                                                                                \
    }
FASTMATH_BIT_CASTS(double, uint64_t)
FASTMATH_BIT_CASTS(float, uint32_t)

/* The smaller and the larger of a and b, each one vector instruction (x86's min and max are
 * exactly these expressions; fmin and fmax are libm calls unless NaN may be ignored): b when
 * either is NaN. Where two would be chained the compiler merges them into compares and
 * masks: clamp with blend there. */
#define FASTMATH_MIN_MAX(real, suffix)                                                           \
    HOT_INLINE real fastmath_min##suffix(real a, real b) { return a < b ? a : b; }               \
    HOT_INLINE real fastmath_max##suffix(real a, real b) { return a > b ? a : b; }
FASTMATH_MIN_MAX(double, )
FASTMATH_MIN_MAX(float, _single)

/* a where `when` holds, else b. Both are computed and one is picked bit by bit: written as
 * `when ? a : b` the compiler would move each computation into its own branch, and a loop with
 * branches is not made into vector code. The pick is one mask operation in vector code. */
HOT_INLINE double blend(int when, double a, double b)
{
    const uint64_t pick_a = (uint64_t)0 - (uint64_t)(when != 0);
    return fastmath_bits_to_double((fastmath_double_to_bits(a) & pick_a) |
                                   (fastmath_double_to_bits(b) & ~pick_a));
}

HOT_INLINE float blend_single(int when, float a, float b)
{
    const uint32_t pick_a = (uint32_t)0 - (uint32_t)(when != 0);
    return fastmath_bits_to_float((fastmath_float_to_bits(a) & pick_a) |
                                  (fastmath_float_to_bits(b) & ~pick_a));
}

#define FASTMATH_LN2 0x1.62e42fefa39efp-1     /* ln 2, rounded */
/* ln 2 split so that i * LN2_HI is exact for |i| < 2^17 (fast_exp's i, even without fused
 * multiply-add) */
#define FASTMATH_LN2_HI 0x1.62e42fefa0000p-1
#define FASTMATH_LN2_LO 0x1.cf79abc9e3b3ap-40

HOT_INLINE double fast_log(double x)
{
    /* the centre nearest to x, c 2^e with c = 1 + k/N (k = N is 2^(e+1), the carry into the
     * exponent), from x's bits rounded to FASTMATH_LOG_BITS bits of mantissa; x - c 2^e is
     * exact (the two are within a factor 2), so r = (x - c 2^e)/(c 2^e) is one rounding of
     * x/(c 2^e) - 1, and one division: no multiplication after it */
    const uint64_t rounded = fastmath_double_to_bits(x) + (1ull << (51 - FASTMATH_LOG_BITS));
    const double centre =
        fastmath_bits_to_double(rounded & ~((1ull << (52 - FASTMATH_LOG_BITS)) - 1));
    /* the exponent as a double with no integer conversion (AVX2 has none for 64-bit integers):
     * its bits put under the mantissa of 2^52 */
    const double e =
        fastmath_bits_to_double((rounded >> 52) | 0x4330000000000000ull) - (0x1p52 + 1023.0);
    const uint64_t k = (rounded >> (52 - FASTMATH_LOG_BITS)) & (FASTMATH_LOG_INTERVALS - 1);
    const double r = (x - centre) / centre, r2 = r * r;
    /* ln(1 + r) = r + r^2 (-1/2 + r/3 - r^2/4), by Estrin's scheme (a short chain of dependent
     * operations, so that one grain alone does not wait on a long Horner chain) */
    const double q = MUL_ADD(r2, -1.0 / 4.0, MUL_ADD(r, 1.0 / 3.0, -1.0 / 2.0));
    const double log1p_r = MUL_ADD(r2, q, r);
    /* e ln 2 + ln c while the division runs, so that the chain after it ends in one addition */
    return MUL_ADD(e, FASTMATH_LN2, fastmath_log_centre[k]) + log1p_r;
}

/* 1/k! for k = 0..15 (the exponential integrator's phi series, integrate.c) */
static const double fastmath_inverse_factorial[16] __attribute__((unused)) = {
    1.0, 1.0, 1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0, 1.0 / 5040.0,
    1.0 / 40320.0, 1.0 / 362880.0, 1.0 / 3628800.0, 1.0 / 39916800.0, 1.0 / 479001600.0,
    1.0 / 6227020800.0, 1.0 / 87178291200.0, 1.0 / 1307674368000.0};

/* sum_{k=0..13} c[k] t^k by Estrin's scheme: pairs, then pairs of pairs, ..., four levels of
 * dependent operations instead of Horner's thirteen (one grain alone is not left waiting) */
HOT_INLINE double poly13(const double c[14], double t)
{
    double t2 = t * t, t4 = t2 * t2, t8 = t4 * t4;
    double a0 = MUL_ADD(c[1], t, c[0]), a1 = MUL_ADD(c[3], t, c[2]);
    double a2 = MUL_ADD(c[5], t, c[4]), a3 = MUL_ADD(c[7], t, c[6]);
    double a4 = MUL_ADD(c[9], t, c[8]), a5 = MUL_ADD(c[11], t, c[10]);
    double a6 = MUL_ADD(c[13], t, c[12]);
    double b0 = MUL_ADD(a1, t2, a0), b1 = MUL_ADD(a3, t2, a2), b2 = MUL_ADD(a5, t2, a4);
    return MUL_ADD(MUL_ADD(a6, t4, b2), t8, MUL_ADD(b1, t4, b0));
}

HOT_INLINE double fast_exp(double y)
{
    y = blend(y < -708.0, -708.0, blend(y > 709.0, 709.0, y));
    /* y = (64 n + j) ln 2 / 64 + r: i = 64 n + j, the nearest integer to y 64 / ln 2, read from
     * the low bits of a shifted sum */
    const double shift = 0x1.8p52;
    double t = MUL_ADD(y, FASTMATH_EXP_STEPS / FASTMATH_LN2, shift);
    uint64_t i_bits = fastmath_double_to_bits(t);
    double i = t - shift;
    double r = MUL_ADD(i, -FASTMATH_LN2_LO / FASTMATH_EXP_STEPS,
                       MUL_ADD(i, -FASTMATH_LN2_HI / FASTMATH_EXP_STEPS, y));
    /* e^r = 1 + r + r^2/2 + ... + r^5/120, |r| <= ln 2 / 128 (truncation below 4e-17) */
    double r2 = r * r;
    double p = MUL_ADD(r2, MUL_ADD(r2, MUL_ADD(r, 1.0 / 120.0, 1.0 / 24.0), MUL_ADD(r, 1.0 / 6.0, 0.5)),
                       1.0 + r);
    /* 2^(j/64) 2^n: n added to the exponent of the table's 2^(j/64) */
    uint64_t step = fastmath_double_to_bits(fastmath_exp2_step[i_bits & (FASTMATH_EXP_STEPS - 1)]);
    return p * fastmath_bits_to_double(step + ((i_bits >> FASTMATH_EXP_BITS) << 52));
}

/* x^0.3435 = Re^0.687 of x = Re^2 (the Schiller-Naumann drag), for 0 <= x < 2^20, taken at
 * x + 2^-200 (one addition where a clamp is a compare and a blend: it leaves x above 2^-147 as
 * it is, and moves 1 + 0.15 Re^0.687 by less than 1e-21 below): c, the nearest to x of
 * the centres with 5 bits of mantissa (32 to a binade), is x's bits rounded; t = (x - c)/c
 * with |t| <= 1/64 (fast_log's division), x^0.3435 = c^0.3435 (1 + t)^0.3435, the first
 * read from a table by x's rounded bits (exponent and top mantissa bits at once), the second a
 * polynomial of degree 6 in t by Estrin's scheme (near-minimax: truncation below 1e-16). One
 * table read and one division (bench/results/engine_notes.md, "The advance on AVX2, third
 * pass").                                                            error ~2e-15 relative
 * Given as a x^0.3435 + b (the drag's rate is stokes + 0.15 stokes Re^0.687): a c^0.3435 is
 * taken while the division runs, so that after the polynomial the chain is one fused
 * multiply-add. */
HOT_INLINE double fast_drag_power_affine(double x, double a, double b)
{
    x = blend(x < 0x1p20, x + 0x1p-200, 0x1.fffffffffffffp19);
    const uint64_t rounded = fastmath_double_to_bits(x) + (1ull << (51 - FASTMATH_DRAG_BITS));
    const uint64_t k = (rounded >> (52 - FASTMATH_DRAG_BITS)) -
                       ((uint64_t)(1023 + FASTMATH_DRAG_LOWEST) << FASTMATH_DRAG_BITS);
    const double c =
        fastmath_bits_to_double(rounded & ~((1ull << (52 - FASTMATH_DRAG_BITS)) - 1));
    const double t = (x - c) / c;
    const double *p = fastmath_drag_poly;
    const double t2 = t * t, t4 = t2 * t2;
    const double a0 = MUL_ADD(p[1], t, p[0]), a1 = MUL_ADD(p[3], t, p[2]);
    const double a2 = MUL_ADD(p[5], t, p[4]);
    const double q = MUL_ADD(MUL_ADD(p[6], t2, a2), t4, MUL_ADD(a1, t2, a0));
    return MUL_ADD(a * fastmath_drag_scale[k], q, b);
}

HOT_INLINE double fast_drag_power(double x)
{
    return fast_drag_power_affine(x, 1.0, 0.0);
}

/* The same in single precision (forces.precision=single), with the terms a single needs:
 *   ln x: x = m 2^e with m in [sqrt(1/2), sqrt(2)), ln m = 2 atanh s, s = (m - 1)/(m + 1),
 *         |s| <= 0.1716, to s^9 (truncation 2e-9 relative); no table: on AVX2 every lane's
 *         table read is a scalar load, which would cost the eight lanes of a single what the
 *         four of a double cost (bench/results/engine_notes.md)
 *   e^y:  |r| <= ln 2 / 2, Taylor series to r^7 (truncation 6e-9 relative)
 * They run twice as many grains per vector operation as the double ones. */

HOT_INLINE float fast_log_single(float x)
{
    /* the bits less those of sqrt(1/2) hold e in their top 9 bits and m's offset below */
    const uint32_t bits = fastmath_float_to_bits(x);
    const uint32_t t = bits - 0x3f3504f3u;
    const float m = fastmath_bits_to_float(bits - (t & 0xff800000u));
    const float e = (float)((int32_t)t >> 23);
    const float f = m - 1.0f, s = f / (m + 1.0f), s2 = s * s, s4 = s2 * s2;
    const float p = MUL_ADD_SINGLE(MUL_ADD_SINGLE(s2, 1.0f / 9.0f, 1.0f / 7.0f), s4,
                                   MUL_ADD_SINGLE(s2, 1.0f / 5.0f, 1.0f / 3.0f));
    const float two_s = s + s;
    return MUL_ADD_SINGLE(e, 0x1.62e430p-1f, MUL_ADD_SINGLE(two_s * s2, p, two_s));
}

HOT_INLINE float fast_exp_single(float y)
{
    y = blend_single(y < -87.0f, -87.0f, blend_single(y > 88.0f, 88.0f, y));
    const float shift = 0x1.8p23f;
    float t = MUL_ADD_SINGLE(y, 0x1.715476p+0f, shift);
    uint32_t n_bits = fastmath_float_to_bits(t);
    float n = t - shift;
    /* ln 2 split so that n * 0x1.62e4p-1 is exact */
    float r = MUL_ADD_SINGLE(n, -0x1.7f7d1cp-20f, MUL_ADD_SINGLE(n, -0x1.62e4p-1f, y));
    float r2 = r * r, r4 = r2 * r2;
    float a0 = MUL_ADD_SINGLE(r, 1.0f, 1.0f), a1 = MUL_ADD_SINGLE(r, 1.0f / 6.0f, 0.5f);
    float a2 = MUL_ADD_SINGLE(r, 1.0f / 120.0f, 1.0f / 24.0f);
    float a3 = MUL_ADD_SINGLE(r, 1.0f / 5040.0f, 1.0f / 720.0f);
    float p = MUL_ADD_SINGLE(MUL_ADD_SINGLE(a3, r2, a2), r4, MUL_ADD_SINGLE(a1, r2, a0));
    return p * fastmath_bits_to_float((n_bits + 127u) << 23); /* times 2^n */
}

/* x^0.3435 for 0 <= x < 2^20 in single: e^(0.3435 ln x), x taken at FLT_MIN or above */
HOT_INLINE float fast_drag_power_single(float x)
{
    return fast_exp_single(0.3435f * fast_log_single(blend_single(x >= FLT_MIN, x, FLT_MIN)));
}

/* a x^0.3435 + b in single, as the double version is called */
HOT_INLINE float fast_drag_power_affine_single(float x, float a, float b)
{
    return MUL_ADD_SINGLE(a, fast_drag_power_single(x), b);
}

HOT_INLINE double fast_power(double x, double p)
{
    /* a select, not a branch: a branch would make the table reads masked gathers */
    double power = fast_exp(p * fast_log(blend(x >= DBL_MIN, x, 1.0)));
    return blend(x >= DBL_MIN, power, 0.0);
}

#endif
