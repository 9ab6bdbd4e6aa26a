/* timers.h: wall-clock timers, one per phase of a time step. */
#ifndef SEDSIM_TIMERS_H
#define SEDSIM_TIMERS_H

#include <time.h>

enum TimerPhase {
    T_ADVANCE,   /* forces, integrator, bed contact */
    T_COLLIDE,   /* grain-grain collisions */
    T_WAIT,      /* waiting for the other ranks (load imbalance) */
    T_TRANSFER,  /* moving grain data between ranks */
    T_OUTPUT,    /* frames, CSV, progress */
    T_SETUP,     /* before step 1: the grains' first sort into cells and their first neighbour
                    list (what LAMMPS does in its setup, outside its loop time) */
    T_TOTAL,
    T_COUNT
};

extern double timer_seconds[T_COUNT];

static inline double wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Usage: double t0 = wall_now(); ...; timer_add(T_ADVANCE, t0); */
static inline void timer_add(int phase, double since)
{
    timer_seconds[phase] += wall_now() - since;
}

#endif
