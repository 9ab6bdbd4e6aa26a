/* test_force_loop.c: the force loop as vector code against the same law one grain at a time.
 *
 * forces_of_grains (the loop the advance runs, which the compiler makes into vector code: SSE,
 * AVX2, AVX-512 or NEON) and forces_at (the same evaluator on one grain, kept out of any loop
 * the compiler could vectorise) must give the same acceleration parts for every grain, to a few
 * units in the last place: the vector code takes the same operations. The sediment law (log-law
 * flow, Schiller-Naumann drag, shear lift) on grains from below the roughness height to above
 * the flow depth, at rest and up to Re above 1000, in double and in single precision (the law
 * gives no ax or ay: the loop must leave those arrays alone). Needs no
 * library but libm, so that it also builds for another CPU (make -C engine aarch64) and runs
 * under an emulator. Prints the largest differences; exits 1 when one passes its bound. */
#include <math.h>
#include <stdio.h>

#include "../src/forces.h"

enum { N = 1000 };

static double radius = 2.5e-4, stokes_rate = 26.0, quad_rate = 1.5e3, re_per_speed = 498.0,
              lift_factor = 0.3, body_az = -6.1;

/* one grain, never inlined into a loop */
__attribute__((noinline)) static Accel one_grain(const Physics *ph, const Grains *g, double z,
                                                 double vx, double vy, double vz)
{
    return forces_at(ph, sediment_law, g, 0, z, vx, vy, vz);
}
__attribute__((noinline)) static Accel_single one_grain_single(const Physics *ph, const Grains *g,
                                                               float z, float vx, float vy,
                                                               float vz)
{
    return forces_at_single(ph, sediment_law_single, g, 0, z, vx, vy, vz);
}

/* |a - b| in units of the larger of |b| and `floor` */
static double gap(double a, double b, double floor)
{
    return fabs(a - b) / fmax(fabs(b), floor);
}

int main(void)
{
    Physics ph = {0};
    ph.fluid.profile = PROFILE_LOG;
    ph.fluid.ustar_kappa = 0.03 / VON_KARMAN;
    ph.fluid.z0 = 1.25e-3 / 30.0;
    ph.fluid.depth = 0.1;
    ph.fluid.log_z0 = fast_log(ph.fluid.z0);
    ph.fluid.log_z0_single = fast_log_single((float)ph.fluid.z0);
    ph.law = sediment_law;
    Grains g = {0};
    g.radius = &radius, g.stokes_rate = &stokes_rate, g.quad_rate = &quad_rate;
    g.re_per_speed = &re_per_speed, g.lift_factor = &lift_factor, g.body_az = &body_az;

    static double z[N], vx[N], vy[N], vz[N], ufx[N], ut[N], ub[N], rate[N], ax[N], ay[N], az[N];
    static float zf[N], vxf[N], vyf[N], vzf[N], ufxf[N], utf[N], ubf[N], ratef[N], axf[N], ayf[N],
        azf[N];
    for (int i = 0; i < N; i++) {
        const double t = (double)i / N;
        z[i] = 1e-5 * pow(2e4, t);                 /* 1e-5 .. 0.2 m: below z0 to above the depth */
        vx[i] = -1.0 + 4.0 * fmod(7.0 * t, 1.0);   /* slips from 0 to several m/s: Re to 1e3+ */
        vy[i] = 0.05 * sin(13.0 * i), vz[i] = -0.2 + 0.4 * fmod(3.0 * t, 1.0);
        if (i % 97 == 0) vx[i] = vy[i] = vz[i] = 0.0; /* at rest */
        zf[i] = (float)z[i], vxf[i] = (float)vx[i], vyf[i] = (float)vy[i], vzf[i] = (float)vz[i];
    }
    /* the law gives no ax or ay, so the loop leaves them alone: a NaN there shows a store */
    for (int i = 0; i < N; i++) ax[i] = ay[i] = NAN, axf[i] = ayf[i] = NAN;
    forces_of_grains(&ph, sediment_law, &g, 0, N, true, z, vx, vy, vz, ufx, ut, ub, rate, ax, ay,
                     az);
    ph.law = sediment_law_single;
    forces_of_grains_single(&ph, sediment_law_single, &g, 0, N, true, zf, vxf, vyf, vzf, ufxf,
                            utf, ubf, ratef, axf, ayf, azf);
    double worst = 0.0, worst_single = 0.0;
    for (int i = 0; i < N; i++) {
        const Accel a = one_grain(&ph, &g, z[i], vx[i], vy[i], vz[i]);
        /* the rate against its own size; the flow and the accelerations against 1 m/s, 1 m/s^2 */
        const double d[5] = {gap(rate[i], a.rate, 1e-300), gap(ufx[i], a.ufx, 1.0),
                             !isnan(ax[i]) || a.ax != 0.0, !isnan(ay[i]) || a.ay != 0.0,
                             gap(az[i], a.az, 1.0)};
        const Accel_single s = one_grain_single(&ph, &g, zf[i], vxf[i], vyf[i], vzf[i]);
        const double ds[5] = {gap(ratef[i], s.rate, 1e-30), gap(ufxf[i], s.ufx, 1.0),
                              !isnan(axf[i]) || s.ax != 0.0f, !isnan(ayf[i]) || s.ay != 0.0f,
                              gap(azf[i], s.az, 1.0)};
        for (int k = 0; k < 5; k++) worst = fmax(worst, d[k]), worst_single = fmax(worst_single, ds[k]);
        if (!isfinite(rate[i] + az[i]) || !(rate[i] > 0.0)) worst = INFINITY;
    }
    printf("force loop against one grain at a time, largest relative difference: double %.3g, "
           "single %.3g\n", worst, worst_single);
    return !(worst <= 1e-14) || !(worst_single <= 1e-6);
}
