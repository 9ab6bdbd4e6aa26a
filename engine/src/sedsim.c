/* sedsim.c: the command line: what it asks for, answered without a run (--help, --schema,
 * --version, --check) or by one (run.h).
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
#include "run.h"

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
            printf("sedsim %s\nkernels: %s; this run would use %s\ngeneric kernels: %s\n",
                   SEDSIM_VERSION, kernels, kernels_chosen(), kernels_generic_target());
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
    if (!diag.count) run_check(&scene, &run.stability, run.warning, sizeof run.warning, &diag);
    /* as "error: key: ..." lines are, so that a reader tells the two apart */
    if (root && !diag.count && run.warning[0]) fprintf(stderr, "warning: %s\n", run.warning);
    if (args.check) {
        if (!diag.count) run_check_placement(&scene, &diag);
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

    if (run_setup(&run, &scene, &diag) != 0) return finish(EXIT_BAD_INPUT, &diag);

    cJSON *physics = run_physics_summary(&scene, &run.stepper);
    char *physics_json = cJSON_PrintUnformatted(physics);
    int opened = 1;
    const Grains *all = run_all_grains(&run); /* collective: rank 0 gets every grain */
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
    char *timing = run_timing_json(&run, &scene, physics, wall, code);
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
