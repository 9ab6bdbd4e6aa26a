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

#include "errors.h"
#include "forces.h"
#include "grains.h"
#include "integrate.h"
#include "output.h"
#include "parallel.h"
#include "params.h"
#include "scene.h"
#include "timers.h"

#ifndef SEDSIM_VERSION
#define SEDSIM_VERSION "0.1.0"
#endif

void scene_place_grains(const Scene *s, Grains *g);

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
    cJSON_AddStringToObject(p, "drag", choice_name("forces.drag", ph->drag));
    cJSON_AddBoolToObject(p, "lift", ph->need_lift);
    cJSON_AddBoolToObject(p, "added_mass", s->added_mass);
    cJSON_AddStringToObject(p, "fluid_profile",
                            ph->need_fluid ? choice_name("fluid.profile", s->profile) : "still");
    cJSON_AddStringToObject(p, "bed", choice_name("bed.kind", s->bed_kind));
    cJSON_AddStringToObject(p, "collisions", "none");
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
    Grains grains;
    Output *output;          /* rank 0 only */
    long steps, frame_stride, progress_stride;
    size_t lo, hi;           /* this rank's share */
    long frames;
} Run;

static void report_blowup(const Run *r, long step, long grain)
{
    const Scene *s = r->scene;
    const Grains *g = &r->grains;
    double d = g->diameter[grain], rho = g->density[grain];
    double tau_stokes = drag_response_time(s, d, rho, 0.0);
    double tau_stiff = drag_response_time(s, d, rho, settling_speed(s, d, rho));
    double tau = tau_stiff < tau_stokes ? tau_stiff : tau_stokes;
    double speed = sqrt(g->vx[grain] * g->vx[grain] + g->vy[grain] * g->vy[grain] +
                        g->vz[grain] * g->vz[grain]);
    char state[120];
    if (isfinite(speed))
        snprintf(state, sizeof state, "its speed %.3g m/s passed time.max_speed = %g m/s", speed,
                 s->max_speed);
    else snprintf(state, sizeof state, "its state is no longer a finite number");
    fprintf(stderr,
            "sedsim: numerical blow-up at step %ld (t = %.6g s): grain %lld, %s.\n"
            "sedsim: time.dt = %g s against the grain's drag response time tau = %.3g s "
            "(Stokes: %.3g s); time.integrator=%s is stable only for dt below about 2 tau.\n"
            "sedsim: a stable choice: time.dt <= %.2g s, or time.integrator=exponential "
            "(stable at any dt).\n",
            step, step * s->dt, (long long)g->id[grain], state, s->dt, tau, tau_stokes,
            choice_name("time.integrator", s->integrator), 0.5 * tau);
}

static int write_frame(Run *r, long step)
{
    if (par_rank() != 0) return 0;
    double t0 = wall_now();
    int err = output_frame(r->output, &r->grains, step, step * r->scene->dt);
    r->frames++;
    timer_add(T_OUTPUT, t0);
    return err;
}

static void progress(const Run *r, long step)
{
    if (par_rank() != 0 || r->progress_stride <= 0) return;
    if (step % r->progress_stride != 0 && step != r->steps) return;
    printf("progress step=%ld steps=%ld t=%.9g\n", step, r->steps, step * r->scene->dt);
    fflush(stdout);
}

/* The time step, phase by phase. Returns an exit code. */
static int run_steps(Run *r)
{
    if (write_frame(r, 0) != 0) return EXIT_OUTPUT;
    for (long step = 1; step <= r->steps; step++) {
        double t0 = wall_now();
        long bad = advance_grains(&r->stepper, &r->grains, r->lo, r->hi);
        timer_add(T_ADVANCE, t0);

        t0 = wall_now();
        par_barrier();
        timer_add(T_WAIT, t0);

        t0 = wall_now();
        par_allgather_state(&r->grains);
        bad = par_min_long(bad < 0 ? LONG_MAX : bad);
        timer_add(T_TRANSFER, t0);

        if (bad != LONG_MAX) {
            if (par_rank() == 0) report_blowup(r, step, bad);
            return EXIT_BLOWUP;
        }
        if ((step % r->frame_stride == 0 || step == r->steps) && write_frame(r, step) != 0)
            return EXIT_OUTPUT;
        progress(r, step);
    }
    return EXIT_DONE;
}

static char *timing_json(const Run *r, const Scene *s, cJSON *physics, double wall, int code)
{
    double mine[5] = {timer_seconds[T_ADVANCE] + timer_seconds[T_COLLIDE], timer_seconds[T_WAIT],
                      timer_seconds[T_TRANSFER], timer_seconds[T_OUTPUT], wall};
    int size = par_size();
    double *all = par_rank() == 0 ? malloc(sizeof mine * (size_t)size) : NULL;
    par_gather_doubles(mine, 5, all);
    if (par_rank() != 0) return NULL;

    static const char *const status[] = {"done", "internal-error", "bad-input", "blowup", "output-error"};
    cJSON *t = cJSON_CreateObject();
    cJSON_AddStringToObject(t, "sedsim_version", SEDSIM_VERSION);
    cJSON_AddStringToObject(t, "status", status[code]);
    cJSON_AddNumberToObject(t, "ranks", size);
    cJSON_AddStringToObject(t, "mode", size > 1 ? choice_name("parallel.mode", s->parallel_mode) : "serial");
    cJSON_AddNumberToObject(t, "particles", (double)r->grains.n);
    cJSON_AddNumberToObject(t, "steps", (double)r->steps);
    cJSON_AddNumberToObject(t, "dt", s->dt);
    cJSON_AddNumberToObject(t, "frames", (double)r->frames);
    cJSON_AddNumberToObject(t, "wall_seconds", wall);
    double particle_steps = (double)r->grains.n * (double)r->steps;
    cJSON_AddNumberToObject(t, "particle_steps_per_second", wall > 0 ? particle_steps / wall : 0);
    cJSON_AddNumberToObject(t, "ns_per_particle_step",
                            particle_steps > 0 ? 1e9 * wall / particle_steps : 0);
    cJSON_AddItemToObject(t, "physics", physics);
    cJSON *c = cJSON_AddObjectToObject(t, "counters");
    cJSON_AddNumberToObject(c, "force_evaluations", (double)r->stepper.counters.force_evaluations);
    cJSON_AddNumberToObject(c, "fluid_evaluations", (double)r->stepper.counters.fluid_evaluations);
    cJSON_AddNumberToObject(c, "lift_evaluations", (double)r->stepper.counters.lift_evaluations);
    cJSON *per = cJSON_AddArrayToObject(t, "per_rank");
    for (int k = 0; k < size; k++) {
        const double *v = all + 5 * k;
        cJSON *e = cJSON_CreateObject();
        cJSON_AddNumberToObject(e, "rank", k);
        cJSON_AddNumberToObject(e, "compute_seconds", v[0]);
        cJSON_AddNumberToObject(e, "communication_seconds", v[1] + v[2]);
        cJSON_AddNumberToObject(e, "waiting_seconds", v[1]);
        cJSON_AddNumberToObject(e, "transfer_seconds", v[2]);
        cJSON_AddNumberToObject(e, "output_seconds", v[3]);
        cJSON_AddNumberToObject(e, "wall_seconds", v[4]);
        cJSON_AddItemToArray(per, e);
    }
    free(all);
    char *text = cJSON_Print(t);
    cJSON_Delete(t);
    return text;
}

/* Exit on every rank with `code` after rank 0 printed the diagnostics. */
static int finish(int code, const Diag *d)
{
    if (par_rank() == 0 && d && d->count) diag_print(d, stderr);
    par_finalize();
    return code;
}

int main(int argc, char **argv)
{
    par_init(&argc, &argv);
    const int root = par_rank() == 0;
    Diag diag = {0};
    Args args;
    parse_args(argc, argv, &args, &diag);

    if (args.help || args.schema || args.version) {
        if (root && args.help) usage(stdout), params_print_help(stdout);
        if (root && args.schema) params_print_schema(stdout);
        if (root && args.version) printf("sedsim %s\n", SEDSIM_VERSION);
        return finish(diag.count ? EXIT_BAD_INPUT : EXIT_DONE, &diag);
    }
    if (diag.count) return finish(EXIT_BAD_INPUT, &diag);

    char count_override[64];
    const char *many_grains[] = {count_override, NULL};
    snprintf(count_override, sizeof count_override, "particles.count=%ld", args.grains);
    Scene scene;
    cJSON *resolved = NULL;
    scene_load(&scene, &resolved, args.grains > 0 ? many_grains : NULL, args.scene_path,
               args.n_overrides, args.overrides, &diag);
    char *scene_json = cJSON_PrintUnformatted(resolved);
    if (args.check) {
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
    if (par_bcast_int(diag.count) != 0) return finish(EXIT_BAD_INPUT, &diag);

    Run run = {.scene = &scene};
    grains_alloc(&run.grains, (size_t)scene.count);
    scene_place_grains(&scene, &run.grains);
    forces_grain_constants(&scene, &run.grains);
    stepper_init(&run.stepper, &scene);
    par_share(run.grains.n, par_rank(), &run.lo, &run.hi);
    run.steps = (long)llround(scene.duration / scene.dt);
    run.frame_stride = scene.output_interval > 0 ? (long)llround(scene.output_interval / scene.dt) : 1;
    if (run.frame_stride < 1) run.frame_stride = 1;
    run.progress_stride = scene.progress_lines > 0
                              ? (long)ceil((double)run.steps / scene.progress_lines) : 0;
    if (run.progress_stride < 1 && scene.progress_lines > 0) run.progress_stride = 1;

    cJSON *physics = physics_summary(&scene, &run.stepper);
    char *physics_json = cJSON_PrintUnformatted(physics);
    int opened = 1;
    if (root) {
        run.output = output_open(outdir, &scene, scene_json, physics_json, &run.grains);
        opened = run.output != NULL;
        if (opened) fprintf(stderr, "sedsim: writing to %s\n", outdir);
    }
    free(scene_json);
    free(physics_json);
    if (!par_bcast_int(opened)) return finish(EXIT_OUTPUT, NULL);

    double t_start = wall_now();
    int code = run_steps(&run);
    double wall = wall_now() - t_start;
    timer_seconds[T_TOTAL] = wall;

    if (root) output_close(run.output);
    char *timing = timing_json(&run, &scene, physics, wall, code);
    if (root) {
        if (output_write_text(outdir, "timing.json", timing) != 0 && code == EXIT_DONE) {
            fprintf(stderr, "sedsim: cannot write %s/timing.json\n", outdir);
            code = EXIT_OUTPUT;
        }
        free(timing);
    } else {
        cJSON_Delete(physics);
    }
    grains_free(&run.grains);
    free(args.overrides);
    return finish(code, NULL);
}
