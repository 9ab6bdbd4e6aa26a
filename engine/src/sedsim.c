/* sedsim.c: the command line and the time-step loop.
 *
 *   sedsim [SCENE.json] [key.path=value ...] [-o OUTDIR]
 *   sedsim N                      the default many-grain scene with N grains
 *   sedsim --help | --schema | --version | --check [SCENE.json] [key=value ...]
 *
 * Exit codes: 0 done, 1 internal error, 2 bad scene or arguments, 3 numerical blow-up,
 * 4 output error. */
#include <cJSON.h>
#include <ctype.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "collide.h"
#include "comm.h"
#include "decomposition.h"
#include "errors.h"
#include "forces.h"
#include "grains.h"
#include "integrate.h"
#include "kernels.h"
#include "output.h"
#include "params.h"
#include "scene_load.h"
#include "schema.h"
#include "scene.h"
#include "scene_init.h"
#include "timers.h"

#ifndef SEDSIM_VERSION
#define SEDSIM_VERSION "0.1.0"
#endif


typedef struct Args {
    int help, schema, version, check;
    const char *scene_path;
    const char *outdir;
    long grains;            /* sedsim N: > 0 */
    int n_overrides;
    char **overrides;
} Args;

static void usage(FILE *out)
{
    fprintf(out,
            "usage: sedsim [SCENE.json] [key.path=value ...] [-o OUTDIR]\n"
            "       sedsim N                 run the default many-grain scene with N grains\n"
            "       mpirun -np P sedsim ...  the same on P ranks (parallel.mode)\n"
            "       sedsim --check [SCENE.json] [key.path=value ...]  validate, print the scene\n"
            "       sedsim --schema          the parameter table as JSON Schema (with units)\n"
            "       sedsim --version\n\n"
            "Writes OUTDIR/particles.h5, OUTDIR/timing.json (and OUTDIR/csv/ with output.csv=true).\n"
            "Without -o each run writes a new folder sedsim-out, sedsim-out-2, ...\n"
            "Exit codes: 0 done, 1 internal error, 2 bad input, 3 numerical blow-up, 4 output error.\n\n");
}

static int is_count(const char *s)
{
    if (!*s) return 0;
    for (; *s; s++)
        if (!isdigit((unsigned char)*s)) return 0;
    return 1;
}

static void parse_args(int argc, char **argv, Args *a, Diag *d)
{
    memset(a, 0, sizeof *a);
    a->overrides = calloc((size_t)argc + 1, sizeof(char *));
    for (int i = 1; i < argc; i++) {
        const char *arg = argv[i];
        if (!strcmp(arg, "--help") || !strcmp(arg, "-h")) a->help = 1;
        else if (!strcmp(arg, "--schema")) a->schema = 1;
        else if (!strcmp(arg, "--version")) a->version = 1;
        else if (!strcmp(arg, "--check")) a->check = 1;
        else if (!strcmp(arg, "-o") || !strcmp(arg, "--output")) {
            if (i + 1 < argc) a->outdir = argv[++i];
            else diag_add(d, "-o", "needs a folder name after it");
        } else if (arg[0] == '-') diag_add(d, arg, "unknown option (sedsim --help)");
        else if (strchr(arg, '=')) a->overrides[a->n_overrides++] = argv[i];
        else if (is_count(arg)) {
            a->grains = strtol(arg, NULL, 10);
            if (a->grains < 1 || a->grains > 20000000)
                diag_add(d, "particles.count", "value %s is out of range; allowed 1 to 2e+07", arg);
        } else if (a->scene_path) diag_add(d, arg, "only one scene file may be given (already '%s')",
                                           a->scene_path);
        else a->scene_path = arg;
    }
}

/* What a run switched on, for timing.json and the HDF5 attributes. */
static cJSON *physics_summary(const Scene *s, const Stepper *st)
{
    const Physics *ph = &st->physics;
    cJSON *p = cJSON_CreateObject();
    cJSON_AddBoolToObject(p, "gravity", s->gravity > 0.0);
    cJSON_AddBoolToObject(p, "buoyancy", s->gravity > 0.0 && s->buoyancy && s->fluid_density > 0.0);
    cJSON_AddStringToObject(p, "drag", choice_name("forces.drag", ph->law.drag));
    cJSON_AddBoolToObject(p, "lift", ph->law.lift);
    cJSON_AddBoolToObject(p, "added_mass", s->added_mass);
    cJSON_AddBoolToObject(p, "magnus", ph->law.magnus);
    cJSON_AddBoolToObject(p, "slope", ph->law.slope);
    cJSON_AddStringToObject(p, "precision", ph->law.single ? "single" : "double");
    cJSON_AddStringToObject(p, "fluid_profile",
                            ph->law.profile != PROFILE_STILL ? choice_name("fluid.profile", s->profile) : "still");
    cJSON_AddStringToObject(p, "bed", choice_name("bed.kind", s->bed_kind));
    cJSON_AddBoolToObject(p, "bed_friction", st->bed_friction > 0.0);
    if (s->bed_kind == BED_ROUGH) /* the fixed grains of one patch of the random bed */
        cJSON_AddNumberToObject(p, "bed_grains", (double)st->rough_bed.n);
    cJSON_AddStringToObject(p, "collisions", s->count > 1 ? choice_name("collisions.model", s->collision_model) : "none");
    cJSON_AddNumberToObject(p, "collision_friction", s->count > 1 && s->collision_model != COLLIDE_NONE
                                                         ? s->collision_friction : 0.0);
    cJSON_AddStringToObject(p, "collision_search", s->count > 1 && s->collision_model != COLLIDE_NONE
                                                       ? choice_name("collisions.search", s->collision_search) : "none");
    cJSON_AddStringToObject(p, "integrator", choice_name("time.integrator", s->integrator));
    return p;
}

/* Picks the output folder: -o as given (it must hold no run), else the first free
 * sedsim-out, sedsim-out-2, ... */
static void choose_outdir(const Args *a, char *out, size_t n, Diag *d)
{
    if (a->outdir) {
        snprintf(out, n, "%s", a->outdir);
        output_dir_free(out, d);
        return;
    }
    for (int k = 1; k < 10000; k++) {
        Diag probe = {0};
        if (k == 1) snprintf(out, n, "sedsim-out");
        else snprintf(out, n, "sedsim-out-%d", k);
        if (output_dir_free(out, &probe) == 0) return;
    }
    diag_add(d, "-o", "no free sedsim-out-K folder here; name one with -o");
}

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
                                of a large scene, every 64th of a small one (a look costs tens
                                of ns, a step of one grain a few hundred) */
    size_t lo, hi;           /* replicated: the share this rank advances */
    long frames;
    long steps_done;         /* the last step completed */
    double min_diameter;
    Stability stability;     /* the stiffest grain against the integrator and dt */
    char warning[512];       /* the accuracy hint, or "" */
} Run;

/* All grains on rank 0 (gathered in domain mode). */
static const Grains *all_grains(Run *r)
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
    const Grains *all = all_grains(r);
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

/* Regroups the grains: move them to the slab that owns them (domain), store them in cell
 * order, and rebuild the halos. The neighbour list is rebuilt at the next collision phase. */
static void regroup(Run *r)
{
    Grains *g = &r->grains;
    double x_lo, x_hi;
    cell_range(r, &x_lo, &x_hi);
    if (r->domain) migrate(r);
    collider_sort_grains(&r->collider, g, x_lo, x_hi);
    if (r->domain) decomp_exchange_halo(g, &r->slab);
    else decomp_share(g->n, comm_rank(), &r->lo, &r->hi);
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
    if (collide && regroup_due) {
        double t0 = wall_now();
        regroup(r);
        timer_add(T_COLLIDE, t0);
    }
}

/* The grains this rank advances, lo..hi-1: its own (domain), or its share (replicated). */
static void advanced_range(const Run *r, size_t *lo, size_t *hi)
{
    *lo = r->domain ? 0 : r->lo;
    *hi = r->domain ? r->grains.n_own : r->hi;
}

/* Collisions and the advance of grains lo..hi-1: every contact of the step found from the state
 * at its start and its kicks added, then every grain advanced. The collisions read only the
 * list entries and the few pairs due to be looked at (see Collider.bucket), so the grains'
 * state is streamed through once, by the advance. */
static AdvanceResult collide_and_advance(Run *r, size_t lo, size_t hi, double x_lo, double x_hi)
{
    Grains *g = &r->grains;
    Collider *c = &r->collider;
    if (c->model != COLLIDE_NONE) {
        double t0 = wall_now();
        collider_begin_step(c, g, lo, hi, x_lo, x_hi);
        collide_step(c, g);
        collider_apply_kicks(c, g, lo, hi);
        timer_add(T_COLLIDE, t0);
    }
    double t0 = wall_now();
    AdvanceResult res = advance_grains(&r->stepper, g, lo, hi);
    const ForceLaw *law = &r->stepper.physics.law;
    if (law->own_spin && law->spin_decay) forces_spin_decay(g, lo, hi, r->stepper.dt);
    timer_add(T_ADVANCE, t0);
    return res;
}

/* The time step, phase by phase: collisions (from the state at the start of the step) and the
 * advance of each grain, the checks, the exchange between ranks, the output. Returns an exit
 * code. */
static int run_steps(Run *r)
{
    Grains *g = &r->grains;
    double x_lo, x_hi;
    cell_range(r, &x_lo, &x_hi);
    const bool collide = r->collider.model != COLLIDE_NONE;
    if (write_frame(r, 0) != 0) return EXIT_OUTPUT;
    if (collide) { /* the setup: sorted grains and their list before step 1 */
        double t0 = wall_now();
        regroup(r);
        size_t lo, hi;
        advanced_range(r, &lo, &hi);
        collider_prepare(&r->collider, g, lo, hi, x_lo, x_hi);
        timer_add(T_SETUP, t0);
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
         * grains came since the regroup), and the extremes of the streamwise velocity */
        double check[5] = {res.max_speed, res.first_bad >= 0 ? -(double)g->id[res.first_bad] : -INFINITY,
                           res.max_step, res.vx_max, -res.vx_min};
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
            const Grains *all = all_grains(r);
            if (comm_rank() == 0) report_blowup(r, all, step, (int64_t)(-check[1]));
            return EXIT_BLOWUP;
        }
        if (too_fast) {
            if (comm_rank() == 0) report_fast_collisions(r, step, check[0]);
            return EXIT_BLOWUP;
        }
        bool regroup_due = collide && collider_moved(&r->collider, check[2]);
        /* the next step's drift: the middle of this step's streamwise velocities, the same on
         * every rank. Grains carried by the flow then rebuild the list only as they move apart
         * from one another (in the bench scene, half as often) */
        const double mid_vx = 0.5 * (check[3] - check[4]);
        r->stepper.drift_x = isfinite(mid_vx) ? mid_vx * r->scene->dt : 0.0;
        exchange(r, regroup_due);
        if ((step % r->frame_stride == 0 || step == r->steps) && write_frame(r, step) != 0)
            return EXIT_OUTPUT;
        if ((step & r->poll_mask) == 0 && comm_rank() == 0) output_poll(r->output);
        r->steps_done = step;
        progress(r, step);
    }
    return EXIT_DONE;
}

static char *timing_json(const Run *r, const Scene *s, cJSON *physics, double wall, int code)
{
    enum { PER_RANK = 17 };
    const Collider *col = &r->collider;
    const CommTraffic *sent = comm_traffic();
    double mine[PER_RANK] = {timer_seconds[T_ADVANCE] + timer_seconds[T_COLLIDE],
                             timer_seconds[T_WAIT], timer_seconds[T_TRANSFER],
                             timer_seconds[T_OUTPUT], wall, (double)col->contacts_total,
                             (double)col->list.rebuilds, col->max_overlap_seen,
                             timer_seconds[T_ADVANCE], timer_seconds[T_COLLIDE],
                             timer_seconds[T_SETUP], sent->messages, sent->message_bytes,
                             sent->gathers, sent->gathered_bytes, sent->reductions,
                             col->impulses ? (double)impulses_cluster_pairs(col->impulses) : 0.0};
    int size = comm_size();
    double *all = comm_rank() == 0 ? malloc(sizeof mine * (size_t)size) : NULL;
    comm_gather_doubles(mine, PER_RANK, all);
    if (comm_rank() != 0) return NULL;

    static const char *const status[] = {"done", "internal-error", "bad-input", "blowup", "output-error"};
    cJSON *t = cJSON_CreateObject();
    cJSON_AddStringToObject(t, "sedsim_version", SEDSIM_VERSION);
    cJSON_AddStringToObject(t, "kernels", kernels_chosen());
    cJSON_AddStringToObject(t, "status", status[code]);
    cJSON_AddNumberToObject(t, "ranks", size);
    cJSON_AddStringToObject(t, "mode", size > 1 ? choice_name("parallel.mode", s->parallel_mode) : "serial");
    cJSON_AddNumberToObject(t, "particles", (double)s->count);
    cJSON_AddNumberToObject(t, "steps", (double)r->steps);
    cJSON_AddNumberToObject(t, "dt", s->dt);
    cJSON_AddNumberToObject(t, "frames", (double)r->frames);
    cJSON_AddNumberToObject(t, "wall_seconds", wall);
    double particle_steps = (double)s->count * (double)r->steps; /* all ranks together */
    cJSON_AddNumberToObject(t, "particle_steps_per_second", wall > 0 ? particle_steps / wall : 0);
    cJSON_AddNumberToObject(t, "ns_per_particle_step",
                            particle_steps > 0 ? 1e9 * wall / particle_steps : 0);
    cJSON_AddItemToObject(t, "physics", physics);
    const Stability *st = &r->stability;
    cJSON *stab = cJSON_AddObjectToObject(t, "stability");
    cJSON_AddNumberToObject(stab, "tau_seconds", st->tau); /* null when infinite */
    cJSON_AddNumberToObject(stab, "tau_stokes_seconds", st->tau_stokes);
    cJSON_AddNumberToObject(stab, "slip_speed", st->slip);
    cJSON_AddNumberToObject(stab, "diameter", st->diameter);
    cJSON_AddNumberToObject(stab, "density", st->density);
    cJSON_AddNumberToObject(stab, "limit_dt_over_tau", st->limit_over_tau);
    cJSON_AddNumberToObject(stab, "limit_dt_seconds", st->limit_dt);
    cJSON_AddNumberToObject(stab, "dt_over_tau", isfinite(st->tau) ? s->dt / st->tau : 0.0);
    cJSON_AddNumberToObject(stab, "predicted_error_hops", st->error);
    cJSON_AddNumberToObject(stab, "accurate_dt_seconds", st->accurate_dt);
    cJSON_AddBoolToObject(stab, "allow_unstable", s->allow_unstable);
    cJSON *warnings = cJSON_AddArrayToObject(t, "warnings");
    if (r->warning[0]) cJSON_AddItemToArray(warnings, cJSON_CreateString(r->warning));
    cJSON *c = cJSON_AddObjectToObject(t, "counters");
    cJSON_AddNumberToObject(c, "force_evaluations", (double)r->stepper.counters.force_evaluations);
    cJSON_AddNumberToObject(c, "fluid_evaluations", (double)r->stepper.counters.fluid_evaluations);
    cJSON_AddNumberToObject(c, "lift_evaluations", (double)r->stepper.counters.lift_evaluations);
    /* each grain counts its own contacts, so every touching pair is counted twice */
    double contacts = 0.0, overlap = 0.0, clustered = 0.0;
    for (int k = 0; k < size; k++)
        contacts += all[PER_RANK * k + 5], overlap = fmax(overlap, all[PER_RANK * k + 7]),
        clustered += all[PER_RANK * k + 16];
    cJSON_AddNumberToObject(c, "contacts", 0.5 * contacts);
    /* hard spheres: touching pairs whose grains touched others too, resolved pair by pair */
    cJSON_AddNumberToObject(c, "clustered_contacts", clustered);
    cJSON_AddNumberToObject(c, "neighbour_list_builds", all[6]);
    cJSON_AddNumberToObject(c, "deepest_overlap_m", overlap);
    cJSON *per = cJSON_AddArrayToObject(t, "per_rank");
    for (int k = 0; k < size; k++) {
        const double *v = all + PER_RANK * k;
        cJSON *e = cJSON_CreateObject();
        cJSON_AddNumberToObject(e, "rank", k);
        cJSON_AddNumberToObject(e, "compute_seconds", v[0]);
        cJSON_AddNumberToObject(e, "advance_seconds", v[8]);
        cJSON_AddNumberToObject(e, "collision_seconds", v[9]);
        cJSON_AddNumberToObject(e, "communication_seconds", v[1] + v[2]);
        cJSON_AddNumberToObject(e, "waiting_seconds", v[1]);
        cJSON_AddNumberToObject(e, "transfer_seconds", v[2]);
        cJSON_AddNumberToObject(e, "output_seconds", v[3]);
        cJSON_AddNumberToObject(e, "setup_seconds", v[10]);
        cJSON_AddNumberToObject(e, "wall_seconds", v[4]);
        cJSON_AddNumberToObject(e, "messages", v[11]);
        cJSON_AddNumberToObject(e, "message_bytes", v[12]);
        cJSON_AddNumberToObject(e, "gathers", v[13]);
        cJSON_AddNumberToObject(e, "gathered_bytes", v[14]);
        cJSON_AddNumberToObject(e, "reductions", v[15]);
        cJSON_AddItemToArray(per, e);
    }
    free(all);
    char *text = cJSON_Print(t);
    cJSON_Delete(t);
    return text;
}

/* The largest diameter and the lightest mass among the grains the scene can hold: its
 * distributions' limits and its listed grains. */
static void grain_extremes(const Scene *s, double *largest, double *lightest)
{
    const Distribution *dd = &s->diameter_dist, *rd = &s->density_dist;
    *largest = dd->max;
    *lightest = rd->min * M_PI / 6.0 * dd->min * dd->min * dd->min;
    for (int i = 0; s->placement == PLACE_LIST && i < s->n_listed; i++) {
        const ListedGrain *lg = &s->listed[i];
        const double d_hi = lg->diameter > 0 ? lg->diameter : dd->max;
        const double d_lo = lg->diameter > 0 ? lg->diameter : dd->min;
        const double rho = lg->density > 0 ? lg->density : rd->min;
        *largest = fmax(*largest, d_hi);
        *lightest = fmin(*lightest, rho * M_PI / 6.0 * d_lo * d_lo * d_lo);
    }
}

/* The checks across keys that a run makes before step 1 and that scene_check cannot (they
 * need the force law or the collider): the time step against the integrator's stability
 * limit for the stiffest grain and against the soft contacts' duration, the grain under the
 * lid. `--check` and the run both call it, so that they never disagree. Returns the number of
 * messages added; fills `st` and the accuracy hint (or ""). */
static int check_run(const Scene *s, Stability *st, char *warning, size_t size, Diag *d)
{
    const int before = d->count;
    *st = scene_stability(s);
    stability_check(s, st, d);
    if (!stability_warning(s, st, warning, size)) warning[0] = '\0';
    double largest, lightest;
    grain_extremes(s, &largest, &lightest);
    if (s->count > 1 && s->collision_model == COLLIDE_SOFT) {
        Collider c;
        collider_init(&c, s, largest);
        double contact_time = soft_contact_time(&c, lightest);
        collider_free(&c);
        if (s->dt > contact_time / 10.0)
            diag_add(d, "time.dt", "value %g s is too long for soft contacts lasting %.3g s "
                     "(collisions.stiffness = %g N/m, the lightest grain %.3g kg); allowed up to "
                     "a tenth of a contact, %.3g s", s->dt, contact_time, s->contact_stiffness,
                     lightest, contact_time / 10.0);
    }
    if (s->top == TOP_WALL && s->placement == PLACE_POINT &&
        s->initial_position[2] + 0.5 * largest > s->domain_size[2])
        diag_add(d, "initial.position", "z = %g m puts the grain above the lid at domain.size z = "
                 "%g m; allowed below it, or domain.top=open", s->initial_position[2], s->domain_size[2]);
    return d->count - before;
}

/* `--check` places randomly placed grains as the run will (the same code, seed and region):
 * a region the placement cannot fill below the 45 % bound is refused by the check too. */
static void check_placement(const Scene *s, Diag *d)
{
    if (s->placement != PLACE_RANDOM) return;
    Grains g = {0};
    grains_alloc(&g, (size_t)s->count);
    scene_place_grains(s, &g, d);
    grains_free(&g);
}

/* Builds the grains, the stepper, the collider and this rank's share or slab. Every rank
 * builds the same grains from the scene; domain mode then keeps only its slab's. Returns the
 * number of messages added (a scene that cannot be set up: exit 2). */
static int setup_run(Run *r, const Scene *s, Diag *d)
{
    Grains *g = &r->grains;
    grains_alloc(g, (size_t)s->count);
    if (scene_place_grains(s, g, d) != 0) return d->count;
    forces_grain_constants(s, g, 0, g->n);
    bool alike = true;
    for (size_t i = 1; i < g->n && alike; i++)
        alike = g->diameter[i] == g->diameter[0] && g->density[i] == g->density[0];
    if (alike) g->constants_mask = 0;
    stepper_init(&r->stepper, s);
    double largest = 0.0;
    r->min_diameter = INFINITY;
    for (size_t i = 0; i < g->n; i++) {
        largest = fmax(largest, g->diameter[i]);
        r->min_diameter = fmin(r->min_diameter, g->diameter[i]);
    }
    Collider *c = &r->collider;
    collider_init(c, s, largest);
    if (s->count < 2) c->model = COLLIDE_NONE; /* one grain: no search at all */
    /* friction turns the grains: their spins are exchanged, written and kicked; soft contacts
     * with friction remember their tangential springs */
    if (c->model != COLLIDE_NONE && c->law.friction > 0.0) g->spinning = true;
    /* grains that turn carry the spin the Magnus force takes; it reads the grain's own slot */
    if (r->stepper.physics.law.magnus && g->spinning) {
        r->stepper.physics.law.own_spin = true;
        g->constants_mask = SIZE_MAX;
    }
    if (c->model == COLLIDE_SOFT && c->law.friction > 0.0) {
        grains_enable_memory(g);
        if (s->parallel_mode == MODE_REPLICATED && comm_size() > 1)
            diag_add(d, "parallel.mode", "replicated on %d ranks cannot keep the tangential springs "
                     "of soft contacts with friction (collisions.friction = %g), which move with the "
                     "grains; allowed: parallel.mode=domain, one rank, or collisions.friction=0",
                     comm_size(), s->collision_friction);
    }

    r->steps = (long)llround(s->duration / s->dt);
    r->frame_stride = s->output_interval > 0 ? (long)llround(s->output_interval / s->dt) : 1;
    if (r->frame_stride < 1) r->frame_stride = 1;
    r->poll_mask = s->count >= 4096 ? 0 : 63;
    r->progress_stride = s->progress_lines > 0 ? (long)ceil((double)r->steps / s->progress_lines) : 0;
    if (r->progress_stride < 1 && s->progress_lines > 0) r->progress_stride = 1;

    int size = comm_size(), rank = comm_rank();
    r->domain = s->parallel_mode == MODE_DOMAIN && size > 1;
    decomp_share(g->n, rank, &r->lo, &r->hi);
    if (!r->domain) return d->count;

    double width = s->domain_size[0] / size;
    r->slab = (Slab){rank * width, rank == size - 1 ? s->domain_size[0] : (rank + 1) * width,
                     s->domain_size[0], 1.001 * c->list.reach};
    if (width < 2.0 * r->slab.halo)
        diag_add(d, "parallel.mode", "domain: %d ranks cut domain.size x = %g m into slabs of %g m, "
                 "narrower than twice a grain diameter plus the neighbour-list skin (%g m); "
                 "allowed up to %d ranks, or "
                 "parallel.mode=replicated", size, s->domain_size[0], width, 2.0 * r->slab.halo,
                 (int)floor(s->domain_size[0] / (2.0 * r->slab.halo)));
    if (d->count) return d->count;
    c->list.periodic_x = false;
    r->stepper.wrap_x = false;
    /* keep this slab's grains (positions start inside the box; wrap the rest first) */
    size_t kept = 0;
    for (size_t i = 0; i < g->n; i++) {
        double x = g->x[i] - s->domain_size[0] * floor(g->x[i] / s->domain_size[0]);
        g->image_x[i] = (int32_t)floor(g->x[i] / s->domain_size[0]);
        g->x[i] = x;
        if (x >= r->slab.lo && x < r->slab.hi) grains_copy(g, kept++, i);
    }
    grains_alloc(&r->everyone, rank == 0 ? g->n : 0);
    g->n = g->n_own = kept;
    return d->count;
}

/* The run's last stdout line, beside the progress lines, for a person reading the terminal:
 * how it ended, how far it got, how long it took and what it left in the folder. */
static void print_summary(const Run *r, const char *outdir, double wall, int code)
{
    static const char *const reason[] = {"done", "internal error", "bad input",
                                         "numerical blow-up", "output error"};
    const Scene *s = r->scene;
    printf("sedsim: %s (exit %d, %s): %ld of %ld steps, %d grain%s, %.6g s simulated in %.3g s "
           "wall; wrote %s/particles.h5 (%ld frame%s), %s/timing.json",
           code == EXIT_DONE ? "finished" : "stopped", code, reason[code], r->steps_done, r->steps,
           s->count, s->count == 1 ? "" : "s", (double)r->steps_done * s->dt, wall, outdir,
           r->frames, r->frames == 1 ? "" : "s", outdir);
    if (s->output_csv) printf(", %s/csv/ (%ld files)", outdir, r->frames);
    printf("\n");
    fflush(stdout);
}

/* Exit on every rank with `code` after rank 0 printed the diagnostics. */
static int finish(int code, const Diag *d)
{
    if (comm_rank() == 0 && d && d->count) diag_print(d, stderr);
    decomp_free();
    comm_finalize();
    return code;
}

int main(int argc, char **argv)
{
    Diag diag = {0};
    Args args;
    parse_args(argc, argv, &args, &diag);
    kernels_chosen(); /* a SEDSIM_KERNELS this binary or CPU cannot run ends here, with exit 2 */
    /* --help, --schema, --version, --check and bad arguments need no MPI: answer them without
     * starting it (the job service checks every scene this way) */
    const int answer_only = args.help || args.schema || args.version || args.check || diag.count;
    if (!answer_only) comm_init(&argc, &argv);
    const int root = comm_rank() == 0;

    if (args.help || args.schema || args.version) {
        if (root && args.help) usage(stdout), params_print_help(stdout);
        if (root && args.schema) params_print_schema(stdout);
        if (root && args.version) {
            char kernels[160];
            kernels_describe(kernels, sizeof kernels);
            printf("sedsim %s\nkernels: %s; this run would use %s\n", SEDSIM_VERSION, kernels,
                   kernels_chosen());
        }
        return finish(diag.count ? EXIT_BAD_INPUT : EXIT_DONE, &diag);
    }
    if (diag.count) return finish(EXIT_BAD_INPUT, &diag);

    /* sedsim N: N quartz grains of 0.5 mm at 5 % solids in a box 20 grains high, carried by the
     * default log-law flow over a rough bed, with hard-sphere collisions */
    char count_override[64], box_override[160], depth_override[64];
    const double d = 5e-4, height = 20 * d;
    double side = fmax(20 * d, sqrt((double)args.grains * M_PI / 6.0 * d * d * d / (0.05 * height)));
    snprintf(count_override, sizeof count_override, "particles.count=%ld", args.grains);
    snprintf(box_override, sizeof box_override, "domain.size=[%.6g, %.6g, %.6g]", side, side, height);
    snprintf(depth_override, sizeof depth_override, "fluid.depth=%.6g", height);
    const char *many_grains[] = {count_override, box_override, depth_override,
                                 "particles.diameter=5e-4", "initial.placement=random",
                                 "initial.velocity=[0, 0, 0]", "bed.kind=rough",
                                 "collisions.model=hard-sphere", "time.duration=0.05",
                                 "output.interval=0.005", NULL};
    Scene scene;
    cJSON *resolved = NULL;
    scene_load(&scene, &resolved, args.grains > 0 ? many_grains : NULL, args.scene_path,
               args.n_overrides, args.overrides, &diag);
    char *scene_json = cJSON_PrintUnformatted(resolved);
    Run run = {.scene = &scene};
    if (!diag.count) check_run(&scene, &run.stability, run.warning, sizeof run.warning, &diag);
    /* as "error: key: ..." lines are, so that a reader tells the two apart */
    if (root && !diag.count && run.warning[0]) fprintf(stderr, "warning: %s\n", run.warning);
    if (args.check) {
        if (!diag.count) check_placement(&scene, &diag);
        if (root && !diag.count) {
            char *pretty = cJSON_Print(resolved);
            printf("%s\n", pretty);
            free(pretty);
        }
        cJSON_Delete(resolved);
        free(scene_json);
        return finish(diag.count ? EXIT_BAD_INPUT : EXIT_DONE, &diag);
    }
    cJSON_Delete(resolved);

    char outdir[4096] = "";
    if (!diag.count && root) choose_outdir(&args, outdir, sizeof outdir, &diag);
    if (comm_bcast_int(diag.count) != 0) return finish(EXIT_BAD_INPUT, &diag);

    if (setup_run(&run, &scene, &diag) != 0) return finish(EXIT_BAD_INPUT, &diag);

    cJSON *physics = physics_summary(&scene, &run.stepper);
    char *physics_json = cJSON_PrintUnformatted(physics);
    int opened = 1;
    const Grains *all = all_grains(&run); /* collective: rank 0 gets every grain */
    if (root) {
        run.output = output_open(outdir, &scene, scene_json, physics_json, all);
        opened = run.output != NULL;
        if (opened) fprintf(stderr, "sedsim: writing to %s\n", outdir);
    }
    free(scene_json);
    free(physics_json);
    if (!comm_bcast_int(opened)) return finish(EXIT_OUTPUT, NULL);

    double t_start = wall_now();
    int code = run_steps(&run);
    if (root) { /* the last batch of frames, within the run's time */
        double t0 = wall_now();
        if (output_flush(run.output) != 0 && code == EXIT_DONE) code = EXIT_OUTPUT;
        timer_add(T_OUTPUT, t0);
    }
    double wall = wall_now() - t_start;
    timer_seconds[T_TOTAL] = wall;

    if (root && output_close(run.output) != 0 && code == EXIT_DONE) code = EXIT_OUTPUT;
    char *timing = timing_json(&run, &scene, physics, wall, code);
    if (root) {
        if (output_write_text(outdir, "timing.json", timing) != 0 && code == EXIT_DONE) {
            fprintf(stderr, "sedsim: cannot write %s/timing.json\n", outdir);
            code = EXIT_OUTPUT;
        }
        free(timing);
        print_summary(&run, outdir, wall, code);
    } else {
        cJSON_Delete(physics);
    }
    grains_free(&run.grains);
    grains_free(&run.everyone);
    collider_free(&run.collider);
    free(scene.listed);
    free(scene.table_z);
    free(scene.table_u);
    free(args.overrides);
    return finish(code, NULL);
}
