/* run.h: one run of a scene on this rank: its grains, collider, stepper, slab and output, how
 * it is set up and checked (run.c), the time-step loop (step.c), and what it reports. */
#ifndef SEDSIM_RUN_H
#define SEDSIM_RUN_H

#include <stdbool.h>
#include <stddef.h>

#include "collide.h"
#include "decomposition.h"
#include "diag.h"
#include "grains.h"
#include "integrate.h"
#include "output.h"
#include "scene.h"

#ifndef SEDSIM_VERSION
#define SEDSIM_VERSION "0.1.0"
#endif

typedef struct cJSON cJSON;

typedef struct Run {
    const Scene *scene;
    Stepper stepper;
    Collider collider;
    Grains grains;           /* this rank's grains (all of them unless domain mode) */
    Grains everyone;         /* domain mode, rank 0: all grains gathered for output */
    bool domain;             /* parallel.mode=domain on several ranks */
    Slab slab;
    Output *output;          /* rank 0 only */
    long steps, frame_stride, progress_stride;
    long poll_mask;          /* steps between looks at the clock for frames kept too long,
                                less one (a power of two: no division in the loop): every step
                                of a large scene, every 64th of a small one, where a look
                                would cost more than the step (bench/results/engine_notes.md) */
    size_t lo, hi;           /* replicated: the share this rank advances */
    long frames;
    long steps_done;         /* the last step completed */
    double min_diameter;
    Stability stability;     /* the stiffest grain against the integrator and dt */
    char warning[512];       /* the accuracy hint, or "" */
} Run;

/* The checks across keys that a run makes before step 1 and that scene_check cannot (they
 * need the force law or the collider). `--check` and the run both call it, so that they never
 * disagree. Returns the number of messages added; fills `st` and the accuracy hint (or ""). */
int run_check(const Scene *s, Stability *st, char *warning, size_t size, Diag *d);
/* `--check` places randomly placed grains as the run will (a region too small is refused). */
void run_check_placement(const Scene *s, Diag *d);
/* Builds the grains, the stepper, the collider and this rank's share or slab. Returns the
 * number of messages added (a scene that cannot be set up: exit 2). */
int run_setup(Run *r, const Scene *s, Diag *d);

/* The time steps (step.c), from the first frame to the last. Returns an exit code. */
int run_steps(Run *r);
/* All grains on rank 0 (gathered in domain mode: a collective). */
const Grains *run_all_grains(Run *r);

/* What the run switched on, for timing.json and the HDF5 attributes. */
cJSON *run_physics_summary(const Scene *s, const Stepper *st);
/* timing.json's text on rank 0 (NULL elsewhere; a collective), taking `physics`. */
char *run_timing_json(const Run *r, const Scene *s, cJSON *physics, double wall, int code);

#endif
