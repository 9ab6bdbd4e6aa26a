/* test_fastmath.c: fast_log, fast_exp and fast_power against libm over many decades.
 * Prints the largest errors and exits 1 when one passes its bound. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#include "../src/fastmath.h"

int main(void)
{
    double worst_pow = 0.0, worst_log = 0.0, worst_exp = 0.0;
    uint64_t state = 0x9E3779B97F4A7C15ull;
    for (long i = 0; i < 2000000; i++) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        double u = (double)(state >> 11) * 0x1p-53;        /* [0, 1) */
        double x = pow(10.0, -300.0 + 600.0 * u);          /* 1e-300 .. 1e300 */
        double y = -700.0 + 1400.0 * u;
        double re_number = pow(10.0, -12.0 + 18.0 * u); /* 1e-12 .. 1e6: the Reynolds numbers */
        double rp = fabs(fast_power(re_number, 0.687) / pow(re_number, 0.687) - 1.0);
        double rl = fabs(fast_log(x) - log(x)) / fmax(1.0, fabs(log(x)));
        double re = fabs(fast_exp(y) / exp(y) - 1.0);
        if (rp > worst_pow) worst_pow = rp;
        if (rl > worst_log) worst_log = rl;
        if (re > worst_exp) worst_exp = re;
    }
    /* the edges: x below the normal range gives 0; exact values where they exist */
    int bad = fast_power(0.0, 0.687) != 0.0 || fast_power(1e-320, 0.687) != 0.0 ||
              fast_log(1.0) != 0.0 || fast_exp(0.0) != 1.0 || fast_power(1.0, 0.687) != 1.0 ||
              !(fast_exp(-1000.0) < 1e-300) || !isfinite(fast_exp(1000.0));
    printf("max relative error: x^0.687 %.3g, ln x %.3g, e^y %.3g; edges %s\n", worst_pow,
           worst_log, worst_exp, bad ? "WRONG" : "ok");
    return bad || worst_pow > 1e-14 || worst_log > 1e-14 || worst_exp > 1e-14;
}
