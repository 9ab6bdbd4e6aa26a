/* test_fastmath.c: fast_log, fast_exp and fast_power against libm over many decades, the drag's
 * power fast_drag_power (Re^0.687 from Re^2) against libm's pow over every Re^2 it takes, and the
 * single-precision fast_log_single and fast_exp_single against libm's double results.
 * Prints the largest errors and exits 1 when one passes its bound (or COUNT is not positive). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "../src/fastmath.h"

/* test_fastmath [COUNT]: COUNT random points (2e6 by default; fewer under an emulator) */
int main(int argc, char **argv)
{
    const long count = argc > 1 ? atol(argv[1]) : 2000000;
    double worst_drag = 0.0, worst_pow = 0.0, worst_log = 0.0, worst_exp = 0.0, worst_logf = 0.0, worst_expf = 0.0;
    uint64_t state = 0x9E3779B97F4A7C15ull;
    for (long i = 0; i < count; i++) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        double u = (double)(state >> 11) * 0x1p-53;        /* [0, 1) */
        double x = pow(10.0, -300.0 + 600.0 * u);          /* 1e-300 .. 1e300 */
        double y = -700.0 + 1400.0 * u;
        double re_number = pow(10.0, -12.0 + 18.0 * u); /* 1e-12 .. 1e6: the Reynolds numbers */
        double rp = fabs(fast_power(re_number, 0.687) / pow(re_number, 0.687) - 1.0);
        double rl = fabs(fast_log(x) - log(x)) / fmax(1.0, fabs(log(x)));
        double re = fabs(fast_exp(y) / exp(y) - 1.0);
        if (rp > worst_pow) worst_pow = rp;
        /* Re^2 from 1e-24 to 2^20 (Re 1e-12 to 1024), and the mantissas of [1, 2) evenly */
        double re2 = i % 2 ? pow(10.0, -24.0 + 30.0 * u) : ldexp(1.0 + u, (int)(i % 40) - 20);
        double rd = fabs(fast_drag_power(re2) / pow(re2, 0.3435) - 1.0);
        if (rd > worst_drag) worst_drag = rd;
        if (rl > worst_log) worst_log = rl;
        if (re > worst_exp) worst_exp = re;
        float xf = (float)pow(10.0, -37.0 + 75.0 * u), yf = (float)(-87.0 + 175.0 * u);
        double rlf = fabs(fast_log_single(xf) - log(xf)) / fmax(1.0, fabs(log(xf)));
        double ref = fabs(fast_exp_single(yf) / exp(yf) - 1.0);
        if (rlf > worst_logf) worst_logf = rlf;
        if (ref > worst_expf) worst_expf = ref;
    }
    /* fast_drag_power at both ends of every centre's interval (where its polynomial errs most)
     * and at the centre itself, over the binades the drag meets (Re^2 from 2^-80 to 2^20) */
    for (int e = -80; e < 20; e++)
        for (int k = 0; k < (1 << FASTMATH_DRAG_BITS); k++) {
            const double step = 0x1p-52, half = 1.0 / (2 << FASTMATH_DRAG_BITS);
            const double c = 1.0 + (double)k / (1 << FASTMATH_DRAG_BITS);
            const double ms[4] = {c, fmax(1.0, c - half), c + half - step, fmin(c + half, 2.0) - step};
            for (int j = 0; j < 4; j++) {
                const double re2 = ldexp(ms[j], e);
                const double rd = fabs(fast_drag_power(re2) / pow(re2, 0.3435) - 1.0);
                if (rd > worst_drag) worst_drag = rd;
            }
        }
    /* the edges: x below the normal range gives 0; exact values where they exist */
    int bad = fast_power(0.0, 0.687) != 0.0 || fast_power(1e-320, 0.687) != 0.0 ||
              fast_log(1.0) != 0.0 || !(fast_drag_power(0.0) < 1e-20) ||
              1.0 + 0.15 * fast_drag_power(1e-100) != 1.0 || fast_exp(0.0) != 1.0 || fast_power(1.0, 0.687) != 1.0 ||
              !(fast_exp(-1000.0) < 1e-300) || !isfinite(fast_exp(1000.0)) ||
              !(fabsf(fast_log_single(1.0f)) < 1e-8f) || fast_exp_single(0.0f) != 1.0f ||
              !(fast_exp_single(-1000.0f) < 1e-37f) || !isfinite(fast_exp_single(1000.0f));
    printf("max relative error: x^0.687 %.3g, (Re^2)^0.3435 %.3g, ln x %.3g, e^y %.3g; single: ln x "
           "%.3g, e^y %.3g; edges %s\n", worst_pow, worst_drag, worst_log, worst_exp, worst_logf, worst_expf, bad ? "WRONG" : "ok");
    return bad || count <= 0 || worst_pow > 1e-14 || worst_drag > 5e-15 || worst_log > 1e-14 || worst_exp > 1e-14 ||
           worst_logf > 4e-7 || worst_expf > 4e-7;
}
