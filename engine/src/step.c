/* step.c: the time-step loop. Each step, phase by phase: the collisions from the state at its
 * start and the advance of every grain, the checks (one reduction), the exchange between
 * ranks (and the regroup when the neighbour list is due), the output. */
#include "run.h"

#include <cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "comm.h"
#include "errors.h"
#include "forces.h"
#include "kernels.h"
#include "params.h"
#include "scene_init.h"
#include "timers.h"

/* Steps between two looks at the grains' streamwise velocities for the drift: a pass of its
 * own over them, which the advance's loop then need not keep two more extremes for */
#define DRIFT_STRIDE 8

/* All grains on rank 0 (gathered in domain mode). */
const Grains *run_all_grains(Run *r)
{
    if (!r->domain) return &r->grains;
    decomp_gather_grains(&r->grains, &r->everyone);
    return &r->everyone;
}

static size_t index_of(const Grains *g, int64_t id)
{
    for (size_t i = 0; i < g->n; i++)
        if (g->id[i] == id) return i;
    return 0;
}

/* The blow-up report names the stiffest grain and the limit that the check before step 1 used
 * (the run went past it only with time.allow_unstable). */
static void report_blowup(const Run *r, const Grains *g, long step, int64_t id)
{
    const Scene *s = r->scene;
    const Stability *st = &r->stability;
    size_t grain = index_of(g, id);
    double speed = sqrt(g->vx[grain] * g->vx[grain] + g->vy[grain] * g->vy[grain] +
                        g->vz[grain] * g->vz[grain]);
    const char *name = choice_name("time.integrator", s->integrator);
    char state[120], verdict[200];
    if (isfinite(speed))
        snprintf(state, sizeof state, "its speed %.3g m/s passed time.max_speed = %g m/s", speed,
                 s->max_speed);
    else snprintf(state, sizeof state, "its state is no longer a finite number");
    if (isfinite(st->limit_dt))
        snprintf(verdict, sizeof verdict, "time.integrator=%s is stable only for dt below %.4g tau "
                 "= %.3g s", name, st->limit_over_tau, st->limit_dt);
    else snprintf(verdict, sizeof verdict, "time.integrator=%s is stable at any dt for the drag, "
                  "so a force or a contact drove it", name);
    fprintf(stderr,
            "sedsim: numerical blow-up at step %ld (t = %.6g s): grain %lld, %s.\n"
            "sedsim: time.dt = %g s against the stiffest drag response time tau = %.3g s (d = %g "
            "m, slip up to %.3g m/s; Stokes: %.3g s); %s.\n"
            "sedsim: a stable choice: time.dt <= %.2g s, or time.integrator=exponential "
            "(stable at any dt).\n",
            step, step * s->dt, (long long)id, state, s->dt, st->tau, st->diameter, st->slip,
            st->tau_stokes, verdict, stability_stable_dt(st));
}

static void report_fast_collisions(const Run *r, long step, double speed)
{
    double allowed = 0.25 * r->min_diameter / speed;
    fprintf(stderr,
            "sedsim: time step too long for collisions at step %ld (t = %.6g s): the fastest grain "
            "(%.3g m/s) moves %.3g m per step, more than a quarter of the smallest diameter "
            "%.3g m, so grains could pass through each other unseen.\n"
            "sedsim: a safe choice: time.dt <= %.2g s.\n",
            step, step * r->scene->dt, speed, speed * r->scene->dt, r->min_diameter, allowed);
}

static int write_frame(Run *r, long step)
{
    double t0 = wall_now();
    const Grains *all = run_all_grains(r);
    int err = 0;
    if (comm_rank() == 0) err = output_frame(r->output, all, step, step * r->scene->dt);
    r->frames++;
    timer_add(T_OUTPUT, t0);
    return comm_bcast_int(err);
}

/* A progress line, after the frames so far are flushed: a reader that sees "progress step=K"
 * finds every frame up to step K in particles.h5. A failed flush is reported by the next
 * frame's write. */
static void progress(const Run *r, long step)
{
    if (comm_rank() != 0 || r->progress_stride <= 0) return;
    if (step % r->progress_stride != 0 && step != r->steps) return;
    double t0 = wall_now();
    output_flush(r->output);
    timer_add(T_OUTPUT, t0);
    printf("progress step=%ld steps=%ld t=%.9g\n", step, r->steps, step * r->scene->dt);
    fflush(stdout);
}

/* x range the cells cover: the whole box, or the slab and its halos (domain mode). */
static void cell_range(const Run *r, double *x_lo, double *x_hi)
{
    *x_lo = r->domain ? r->slab.lo - r->slab.halo : 0.0;
    *x_hi = r->domain ? r->slab.hi + r->slab.halo : r->scene->domain_size[0];
}

/* Domain mode: hands grains that left the slab to their new owner; arrivals get their force
 * constants. */
static void migrate(Run *r)
{
    size_t first_new = decomp_migrate(&r->grains, &r->slab);
    forces_grain_constants(r->scene, &r->grains, first_new, r->grains.n_own);
}

/* Regroups the grains: move them to the slab that owns them (domain) or give every rank the
 * contact memory of every share (replicated: the shares change), store them in cell order,
 * and rebuild the halos. The neighbour list is rebuilt at the next collision phase. The sort
 * is timed as `sort_phase`, the moves between ranks as `transfer_phase` (on one rank, where
 * nothing moves between ranks, the halo's periodic copies are the sort's). */
static void regroup(Run *r, int sort_phase, int transfer_phase)
{
    if (comm_size() == 1) transfer_phase = sort_phase;
    Grains *g = &r->grains;
    double x_lo, x_hi;
    cell_range(r, &x_lo, &x_hi);
    double t0 = wall_now();
    if (r->domain) migrate(r);
    else if (g->memory) decomp_allgather_memory(g, r->collider.step);
    timer_add(transfer_phase, t0);
    t0 = wall_now();
    collider_sort_grains(&r->collider, g, x_lo, x_hi);
    timer_add(sort_phase, t0);
    t0 = wall_now();
    if (r->domain) decomp_exchange_halo(g, &r->slab);
    else decomp_share(g->n, comm_rank(), &r->lo, &r->hi);
    timer_add(transfer_phase, t0);
}

/* After the advance: share the new state (replicated) or refresh the halos (domain); regroup
 * when the neighbour list is due. */
static void exchange(Run *r, bool regroup_due)
{
    const bool collide = r->collider.model != COLLIDE_NONE;
    if (comm_size() > 1) { /* the ranks are in step since the checks' reduction */
        double t0 = wall_now();
        if (!r->domain) decomp_allgather_state(&r->grains);
        else if (collide && !regroup_due) decomp_refresh_halo_finish(&r->grains, true);
        else {
            decomp_refresh_halo_finish(&r->grains, false);
            migrate(r);
        }
        timer_add(T_TRANSFER, t0);
    }
    if (collide && regroup_due) regroup(r, T_COLLIDE, T_TRANSFER);
}

/* Domain mode on several ranks, after the list's build (every rank builds in the step after a
 * regroup): the neighbours' refreshes carry only the halo copies the list names. */
static void trim_halo(Run *r)
{
    Grains *g = &r->grains;
    const Collider *c = &r->collider;
    if (!r->domain || comm_size() == 1 || c->search != SEARCH_CELLS) return;
    double t0 = wall_now();
    unsigned char *listed = decomp_halo_marks(g);
    neighbours_mark_partners(&c->list, g->n_own, g->n, listed);
    decomp_trim_halo(g, listed);
    timer_add(T_TRANSFER, t0);
}

/* Builds the neighbour list of grains lo..hi-1 if it is due (timed as `phase`), and trims the
 * halo after a build (timed as transfer). */
static void prepare_list(Run *r, size_t lo, size_t hi, double x_lo, double x_hi, int phase)
{
    double t0 = wall_now();
    const long builds = r->collider.list.rebuilds;
    collider_prepare(&r->collider, &r->grains, lo, hi, x_lo, x_hi);
    timer_add(phase, t0);
    if (r->collider.list.rebuilds != builds) trim_halo(r);
}

/* The grains this rank advances, lo..hi-1: its own (domain), or its share (replicated). */
static void advanced_range(const Run *r, size_t *lo, size_t *hi)
{
    *lo = r->domain ? 0 : r->lo;
    *hi = r->domain ? r->grains.n_own : r->hi;
}

/* Collisions and the advance of grains lo..hi-1: every contact of the step found from the state
 * at its start and its kicks added, then every grain advanced. The collisions read only the
 * list entries and the few pairs due to be looked at (see neighbours.h), so the grains'
 * state is streamed through once, by the advance. */
static AdvanceResult collide_and_advance(Run *r, size_t lo, size_t hi, double x_lo, double x_hi)
{
    Grains *g = &r->grains;
    Collider *c = &r->collider;
    if (c->model != COLLIDE_NONE) {
        prepare_list(r, lo, hi, x_lo, x_hi, T_COLLIDE);
        double t0 = wall_now();
        collider_begin_step(c, g, lo, hi, x_lo, x_hi); /* the list is built */
        collide_step(c, g);
        collider_apply_kicks(c, g, lo, hi);
        timer_add(T_COLLIDE, t0);
    }
    double t0 = wall_now();
    AdvanceResult res = advance_grains(&r->stepper, g, lo, hi);
    timer_add(T_ADVANCE, t0);
    return res;
}

/* The time step, phase by phase: collisions (from the state at the start of the step) and the
 * advance of each grain, the checks, the exchange between ranks, the output. Returns an exit
 * code. */
int run_steps(Run *r)
{
    Grains *g = &r->grains;
    double x_lo, x_hi;
    cell_range(r, &x_lo, &x_hi);
    const bool collide = r->collider.model != COLLIDE_NONE;
    if (write_frame(r, 0) != 0) return EXIT_OUTPUT;
    if (collide) { /* the setup: sorted grains and their list before step 1 */
        regroup(r, T_SETUP, T_SETUP);
        size_t lo, hi;
        advanced_range(r, &lo, &hi);
        prepare_list(r, lo, hi, x_lo, x_hi, T_SETUP);
    }
    for (long step = 1; step <= r->steps; step++) {
        size_t lo, hi;
        advanced_range(r, &lo, &hi);
        r->stepper.physics.time = (double)(step - 1) * r->scene->dt;
        AdvanceResult res = collide_and_advance(r, lo, hi, x_lo, x_hi);
        if (r->domain && collide && comm_size() > 1) {
            /* the halo copies' new state is sent now: it passes while the ranks wait for one
             * another in the checks' reduction (exchange() receives it) */
            double t0 = wall_now();
            decomp_refresh_halo_start(g, &r->slab);
            timer_add(T_TRANSFER, t0);
        }

        /* checks, in one reduction: the fastest grain, the first blown-up id, the farthest move
         * of this step less its drift (their sum over steps bounds how much closer any two
         * grains came since the regroup), and every DRIFT_STRIDE steps the extremes of the
         * streamwise velocity */
        const bool drift_due = collide && (step - 1) % DRIFT_STRIDE == 0;
        double vx_max = -INFINITY, vx_min = INFINITY;
        if (drift_due) { /* the list's bookkeeping: timed with the collisions */
            double t0 = wall_now();
            grains_vx_range(g, lo, hi, &vx_max, &vx_min);
            timer_add(T_COLLIDE, t0);
        }
        double check[5] = {res.max_speed, res.first_bad >= 0 ? -(double)g->id[res.first_bad] : -INFINITY,
                           res.max_step, vx_max, -vx_min};
        if (comm_size() > 1) { /* the step's first collective: here every rank waits for the
                                  slowest, and the five numbers themselves take microseconds */
            double t0 = wall_now();
            comm_max_doubles(check, 5);
            timer_add(T_WAIT, t0);
        }
        const bool blown_up = check[1] > -INFINITY;
        const bool too_fast = collide && check[0] * r->scene->dt > 0.25 * r->min_diameter;
        if (blown_up || too_fast) decomp_refresh_halo_finish(g, false); /* before the reports' messages */
        if (blown_up) {
            if (!r->domain) decomp_allgather_state(g);
            const Grains *all = run_all_grains(r);
            if (comm_rank() == 0) report_blowup(r, all, step, (int64_t)(-check[1]));
            return EXIT_BLOWUP;
        }
        if (too_fast) {
            if (comm_rank() == 0) report_fast_collisions(r, step, check[0]);
            return EXIT_BLOWUP;
        }
        bool regroup_due = collide && collider_moved(&r->collider, check[2]);
        /* the next steps' drift: the middle of the streamwise velocities, the same on every
         * rank. Grains carried by the flow then rebuild the list only as they move apart from
         * one another (bench/results/engine_notes.md). Any drift keeps the bound above true, so
         * it is refreshed only every DRIFT_STRIDE steps, by a pass of its own */
        if (drift_due) {
            const double mid_vx = 0.5 * (check[3] - check[4]);
            r->stepper.drift_x = isfinite(mid_vx) ? mid_vx * r->scene->dt : 0.0;
        }
        exchange(r, regroup_due);
        if ((step % r->frame_stride == 0 || step == r->steps) && write_frame(r, step) != 0)
            return EXIT_OUTPUT;
        if ((step & r->poll_mask) == 0 && comm_rank() == 0) output_poll(r->output);
        r->steps_done = step;
        progress(r, step);
    }
    return EXIT_DONE;
}
