/* test_fastmath.c: the tabulated x^0.687 and ln x against libm over many decades.
 * Prints the largest relative errors and exits 1 when one passes its bound. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#include "../src/fastmath.h"

int main(void)
{
    fastmath_init();
    double worst_pow = 0.0, worst_log = 0.0;
    uint64_t state = 0x9E3779B97F4A7C15ull;
    for (long i = 0; i < 2000000; i++) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        double u = (double)(state >> 11) * 0x1p-53;        /* [0, 1) */
        double x = pow(10.0, -12.0 + 18.0 * u);            /* 1e-12 .. 1e6 */
        double rp = fabs(fast_power(&re_power_0687, x) / pow(x, 0.687) - 1.0);
        double rl = fabs(fast_log(&natural_log, x) - log(x)) / fmax(1.0, fabs(log(x)));
        if (rp > worst_pow) worst_pow = rp;
        if (rl > worst_log) worst_log = rl;
    }
    int bad = fast_power(&re_power_0687, 0.0) != 0.0 || !isnan(fast_log(&natural_log, -1.0));
    printf("max relative error: x^0.687 %.3g, ln x %.3g\n", worst_pow, worst_log);
    return bad || worst_pow > 1e-13 || worst_log > 1e-12;
}
