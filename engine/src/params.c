/* params.c: the parameter table and everything that reads it (scene files, overrides, range
 * checks, --help, --schema). */
#include "params.h"

#include <cJSON.h>
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *const profile_choices[] = {"still", "uniform", "linear", "log", "power", "table",
                                              NULL};
static const char *const drag_choices[] = {"none", "constant", "stokes", "schiller-naumann", NULL};
static const char *const bed_choices[] = {"none", "flat", "rough", "lattice", NULL};
static const char *const top_choices[] = {"wall", "open", NULL};
static const char *const placement_choices[] = {"point", "random", "lattice", "list", NULL};
static const char *const search_choices[] = {"cells", "all-pairs", NULL};
static const char *const distribution_choices[] = {"fixed", "uniform", "normal", "lognormal", NULL};
static const char *const integrator_choices[] = {"euler", "nsv", "verlet", "rk4", "exponential",
                                                 NULL};
static const char *const mode_choices[] = {"replicated", "domain", NULL};
static const char *const precision_choices[] = {"double", "single", NULL};

#define AT(field) offsetof(Scene, field)
#define NUM(key, unit, def, lo, hi, field, help) {key, P_NUMBER, unit, def, lo, hi, NULL, AT(field), help}
#define INT(key, def, lo, hi, field, help) {key, P_INTEGER, "", def, lo, hi, NULL, AT(field), help}
#define BOOL(key, def, field, help) {key, P_BOOL, "", def, 0, 1, NULL, AT(field), help}
#define CHOICE(key, def, list, field, help) {key, P_CHOICE, "", def, 0, 0, list, AT(field), help}
#define DIST(key, unit, def, lo, hi, field, help) {key, P_DIST, unit, def, lo, hi, NULL, AT(field), help}
#define VEC3(key, unit, def, lo, hi, field, help) {key, P_VEC3, unit, def, lo, hi, NULL, AT(field), help}

/* The default scene: one 0.5 mm quartz grain saltating over a flat bed in a log-law flow of
 * water at 20 C (u* = 0.03 m/s, a Shields parameter of about 0.11: above the threshold). */
const ParamSpec param_table[] = {
    INT("particles.count", "1", 1, 2e7, count, "number of grains"),
    DIST("particles.diameter", "m", "5e-4", 1e-6, 0.1, diameter_dist,
         "grain diameter d (sand: 6.25e-5 to 2e-3 m), or a distribution "
         "{\"distribution\": \"uniform|normal|lognormal\", \"mean\", \"std\", \"min\", \"max\"}"),
    DIST("particles.density", "kg/m^3", "2650", 1, 25000, density_dist,
         "grain density rho_s (quartz: 2650 kg/m^3), or a distribution as for the diameter"),

    NUM("fluid.density", "kg/m^3", "998.2", 0, 20000, fluid_density,
        "fluid density rho_f (water at 20 C: 998.2 kg/m^3; 0 for vacuum)"),
    NUM("fluid.viscosity", "Pa s", "1.002e-3", 1e-7, 100, viscosity,
        "dynamic viscosity mu of the fluid (water at 20 C: 1.002e-3 Pa s)"),
    CHOICE("fluid.profile", "\"log\"", profile_choices, profile,
           "streamwise velocity profile u(z): still, uniform (U), linear (U z/H), "
           "log ((u_star/kappa) ln(z/z0)), power (U (z/H)^p), table (fluid.table)"),
    NUM("fluid.velocity", "m/s", "0", -20, 20, velocity,
        "uniform speed U, or the surface speed U of the linear and power profiles"),
    NUM("fluid.shear_velocity", "m/s", "0.03", 0, 2, shear_velocity,
        "shear velocity u* of the log law"),
    NUM("fluid.roughness", "m", "1.25e-3", 1e-7, 1, roughness,
        "bed roughness height k_s of the log law (z0 = k_s/30; k_s is about 2 to 3 d)"),
    NUM("fluid.depth", "m", "0.1", 1e-4, 1000, depth,
        "flow depth H: the profile is held at its surface value above it"),
    NUM("fluid.power_exponent", "", "0.142857142857", 0.01, 1, power_exponent,
        "exponent p of the power profile (1/7 for a turbulent channel)"),

    {"fluid.table", P_TABLE, "m, m/s", "[]", -20, 20, NULL, 0,
     "profile=table: u(z) as a CSV file (relative to the scene file; a header naming z and u, "
     "u_x, Ux, U_0 or U:0, or none and then the first two columns; # comments allowed, e.g. "
     "OpenFOAM's line sampling) or "
     "a list of [z, u] pairs; z increasing, linear between samples and from 0 at the bed, held "
     "above the last"},

    NUM("forces.gravity", "m/s^2", "9.81", 0, 100, gravity,
        "gravitational acceleration g along -z (0 switches weight and buoyancy off)"),
    BOOL("forces.buoyancy", "true", buoyancy, "buoyancy rho_f g V, acting upwards"),
    CHOICE("forces.drag", "\"schiller-naumann\"", drag_choices, drag,
           "drag law: none, constant (Cd), stokes (24/Re), schiller-naumann "
           "(24/Re (1 + 0.15 Re^0.687), 0.44 from Re = 1000)"),
    NUM("forces.drag_coefficient", "", "0.44", 0, 100, drag_coefficient,
        "drag coefficient Cd of the constant law (0.4 to 0.5 in the Newton regime)"),
    BOOL("forces.lift", "true", lift,
         "shear lift 1/2 CL rho_f (pi/4) d^2 (du_top^2 - du_bot^2), vertical"),
    NUM("forces.lift_coefficient", "", "0.2", 0, 10, lift_coefficient,
        "lift coefficient CL (0.2 in Wiberg and Smith's saltation model)"),
    BOOL("forces.added_mass", "false", added_mass,
         "added mass: Cm rho_f V joins the grain's inertia"),
    NUM("forces.added_mass_coefficient", "", "0.5", 0, 5, added_mass_coefficient,
        "added-mass coefficient Cm (0.5 for a sphere)"),
    BOOL("forces.magnus", "false", magnus,
         "Magnus force C (pi/8) rho_f d^3 (omega - omega_f) x (v - u_f) on a spinning grain "
         "(Rubinow and Keller 1961); omega_f = (1/2) du/dz about y is the flow's own rotation. "
         "omega is the grain's own angular velocity where friction turns the grains (bed or "
         "collisions), else initial.spin decaying in the fluid"),
    NUM("forces.magnus_coefficient", "", "1", 0, 2, magnus_coefficient,
        "coefficient C of the Magnus force"),
    VEC3("initial.spin", "rad/s", "[0, 0, 0]", -1e5, 1e5, spin,
         "angular velocity [wx, wy, wz] of every grain at t = 0 (forces.magnus)"),
    CHOICE("forces.precision", "\"double\"", precision_choices, force_precision,
           "arithmetic of the flow and the forces on each grain: double, or single (about 7 "
           "digits, and twice the grains per vector operation: for many-grain runs, where the "
           "force law is most of a step). Positions, velocities, the integrator and the "
           "collisions stay double; single's rounding sets a floor of 1e-8 to 1e-6 under the "
           "integrators' error (bench/results/work_precision.md)"),
    BOOL("forces.spin_decay", "true", spin_decay,
         "the fluid's viscous torque slows the spin: omega(t) = omega0 exp(-60 mu t / (rho_s d^2)) "
         "(with forces.magnus)"),

    CHOICE("bed.kind", "\"rough\"", bed_choices, bed_kind,
           "the bed at z = 0: none, flat (a plane), rough (a random layer of fixed grains of "
           "several sizes on the plane, seeded), or lattice (fixed grains on a square lattice)"),
    NUM("bed.restitution", "", "0.65", 0, 1, bed_restitution,
        "normal coefficient of restitution e of a grain hitting the bed"),
    NUM("bed.tangential_restitution", "", "1", 0, 1, bed_tangential_restitution,
        "flat floor: fraction of the along-bed velocity a grain keeps at an impact, before "
        "friction (1: no loss but friction's)"),
    NUM("bed.friction", "", "0.3", 0, 2, bed_friction,
        "Coulomb sliding friction coefficient mu of a grain on the bed and its fixed grains "
        "(0: frictionless; then grains do not turn at the bed)"),
    NUM("bed.rolling_friction", "", "0.05", 0, 1, bed_rolling_friction,
        "rolling resistance: a torque mu_r |F_n| r against a grain rolling on the bed (with "
        "bed.friction above 0)"),
    NUM("bed.slope", "degree", "0", -60, 60, bed_slope,
        "the bed's downstream inclination theta: the frame is the bed's (z normal to it, x "
        "down it), so weight and buoyancy act g cos(theta) along -z and g sin(theta) along +x"),

    NUM("bed.grain_diameter", "m", "0", 0, 0.1, bed_grain_diameter,
        "mean diameter of the fixed grains of a rough or lattice bed (0: the mean grain "
        "diameter)"),
    NUM("bed.size_spread", "", "0.2", 0, 0.9, bed_size_spread,
        "rough bed: its grains' diameters are uniform within +- this fraction of "
        "bed.grain_diameter"),
    INT("bed.seed", "1", 0, 2147483647, bed_seed,
        "seed of the rough bed's random layer (same seed, same bed)"),

    CHOICE("collisions.model", "\"hard-sphere\"", contact_law_names, collision_model,
           "grain-grain collisions: none, hard-sphere (an impulse along the line of centres for "
           "touching, approaching pairs), soft (linear spring-dashpot contact)"),
    NUM("collisions.restitution", "", "0.9", 0, 1, collision_restitution,
        "coefficient of restitution e of grain-grain collisions (1: elastic)"),
    CHOICE("collisions.search", "\"cells\"", search_choices, collision_search,
           "how touching pairs are found: cells (linked cells, O(N)) or all-pairs (O(N^2))"),
    NUM("collisions.skin", "m", "0", 0, 0.1, collision_skin,
        "margin of the neighbour list beyond contact; it is rebuilt once two grains may have "
        "come this much closer (0: 0.4 x the largest diameter)"),
    NUM("collisions.stiffness", "N/m", "1e4", 1e-3, 1e12, contact_stiffness,
        "spring stiffness k of soft contacts; the dashpot is set from the restitution"),
    NUM("collisions.friction", "", "0", 0, 2, collision_friction,
        "Coulomb friction coefficient mu between grains (0: frictionless, and contacts turn no "
        "grain; quartz on quartz about 0.5)"),
    NUM("collisions.tangential_restitution", "", "0.35", -1, 1, collision_tangential_restitution,
        "hard-sphere: Walton's beta0, the fraction of the contact point's sliding reversed by a "
        "sticking impact (-1: none; glass beads about 0.35)"),
    NUM("collisions.tangential_stiffness", "N/m", "0", 0, 1e12, contact_tangential_stiffness,
        "soft: stiffness kt of the tangential spring of a sticking contact (0: 2/7 of "
        "collisions.stiffness)"),
    NUM("collisions.tangential_damping", "", "0.5", 0, 1, contact_tangential_damping,
        "soft: rate of the tangential dashpot over the normal one's (gamma_t / gamma_n, as "
        "LAMMPS gran/hooke/history; 0: none)"),

    VEC3("domain.size", "m", "[1, 0.1, 0.1]", 1e-6, 1e6, domain_size,
         "box [Lx, Ly, Lz] above the bed; periodic in x and y"),
    CHOICE("domain.top", "\"wall\"", top_choices, top,
           "the lid at z = Lz: wall (grains bounce off it with bed.restitution) or open"),

    VEC3("initial.position", "m", "[0, 0.05, 0.001]", -1e6, 1e6, initial_position,
         "position [x, y, z] of the grain's centre at t = 0 (z is the height above the bed)"),
    VEC3("initial.velocity", "m/s", "[0.2, 0, 0.15]", -100, 100, initial_velocity,
         "velocity [vx, vy, vz] of the grain at t = 0"),

    CHOICE("initial.placement", "\"point\"", placement_choices, placement,
           "where grains start: point (one grain at initial.position), random (no overlaps, "
           "seeded), lattice (a cubic lattice from the region's bottom up), list (initial.grains)"),
    VEC3("initial.region_min", "m", "[0, 0, 0]", -1e6, 1e6, region_min,
         "lower corner of the region random and lattice fill (clipped to the domain)"),
    VEC3("initial.region_max", "m", "[1e6, 1e6, 1e6]", -1e6, 1e6, region_max,
         "upper corner of that region (clipped to the domain)"),
    INT("initial.seed", "1", 0, 2147483647, seed,
        "seed of the random placement and distributions (same seed, same grains, any ranks)"),
    NUM("initial.velocity_spread", "m/s", "0", 0, 100, velocity_spread,
        "random and lattice: standard deviation of a random velocity added per component"),
    {"initial.grains", P_GRAINS, "m, m/s, m, kg/m^3", "[]", 0, 0, NULL, 0,
     "placement=list: [{\"position\": [x,y,z], \"velocity\": [vx,vy,vz], \"diameter\": d, "
     "\"density\": rho}, ...]; diameter and density are optional"},

    NUM("time.dt", "s", "1e-5", 1e-9, 10, dt, "time step"),
    NUM("time.duration", "s", "1", 0, 1e6, duration, "simulated time"),
    CHOICE("time.integrator", "\"exponential\"", integrator_choices, integrator,
           "time integrator: euler (explicit), nsv (the lesson's Newton-Stormer-Verlet update), "
           "verlet (velocity Verlet), rk4 (classic Runge-Kutta), exponential (drag relaxation "
           "solved exactly over each step: stable at any dt)"),
    BOOL("time.nsv_half_term", "false", nsv_half_term,
         "nsv only: add the lesson's optional 1/2 a dt^2 to the position update"),
    NUM("time.max_speed", "m/s", "100", 1e-6, 1e5, max_speed,
        "a grain faster than this counts as a numerical blow-up (exit 3)"),
    BOOL("time.allow_unstable", "false", allow_unstable,
         "run a time step past the integrator's stability limit for the grains' drag response "
         "time anyway (to watch it blow up); without it such a scene is refused (exit 2)"),

    NUM("output.interval", "s", "1e-3", 0, 1e6, output_interval,
        "simulated time between frames (rounded to whole steps; 0: every step)"),
    NUM("output.flush_interval", "s", "0.5", 0, 3600, output_flush_interval,
        "wall-clock time a frame may wait in memory before it is written and flushed to "
        "particles.h5 (frames are also flushed before each progress line; 0: every frame at "
        "once, slower)"),
    BOOL("output.csv", "false", output_csv,
         "also write csv/trajectory.K.csv, one file per frame, for ParaView"),
    NUM("output.progress", "", "100", 0, 10000, progress_lines,
        "number of progress lines printed over the run"),

    CHOICE("parallel.mode", "\"domain\"", mode_choices, parallel_mode,
           "how ranks share the work under mpirun: replicated (every rank holds all grains, "
           "advances its share, all-gather each step) or domain (each rank owns a slab of the "
           "box in x; halo exchange and migration)"),
};
const int param_count = (int)(sizeof param_table / sizeof param_table[0]);

static const ParamSpec *find_spec(const char *key)
{
    for (int i = 0; i < param_count; i++)
        if (strcmp(param_table[i].key, key) == 0) return &param_table[i];
    return NULL;
}

/* Is `prefix` a section (a.b) above some parameter? */
static bool is_section(const char *prefix)
{
    size_t n = strlen(prefix);
    for (int i = 0; i < param_count; i++)
        if (strncmp(param_table[i].key, prefix, n) == 0 && param_table[i].key[n] == '.') return true;
    return false;
}

static int edit_distance(const char *a, const char *b)
{
    int la = (int)strlen(a), lb = (int)strlen(b);
    if (la > 63 || lb > 63) return 99;
    int row[64];
    for (int j = 0; j <= lb; j++) row[j] = j;
    for (int i = 1; i <= la; i++) {
        int diag = row[0];
        row[0] = i;
        for (int j = 1; j <= lb; j++) {
            int up = row[j];
            int best = diag + (a[i - 1] != b[j - 1]);
            if (row[j] + 1 < best) best = row[j] + 1;
            if (row[j - 1] + 1 < best) best = row[j - 1] + 1;
            row[j] = best;
            diag = up;
        }
    }
    return row[lb];
}

static void unknown_key(Diag *d, const char *key)
{
    const char *best = NULL;
    int best_dist = 5;
    for (int i = 0; i < param_count; i++) {
        int dist = edit_distance(key, param_table[i].key);
        if (dist < best_dist) best_dist = dist, best = param_table[i].key;
    }
    if (best)
        diag_add(d, key, "unknown key; did you mean '%s'? (sedsim --help lists every key)", best);
    else
        diag_add(d, key, "unknown key (sedsim --help lists every key)");
}

static void describe_value(const cJSON *v, char *buf, size_t n)
{
    char *text = cJSON_PrintUnformatted(v);
    snprintf(buf, n, "%s", text ? text : "?");
    if (strlen(buf) > 60) strcpy(buf + 57, "...");
    free(text);
}

static void range_text(const ParamSpec *s, char *buf, size_t n)
{
    if (s->type == P_CHOICE) {
        size_t used = 0;
        buf[0] = '\0';
        for (int i = 0; s->choices[i]; i++)
            used += (size_t)snprintf(buf + used, used < n ? n - used : 0, "%s%s", i ? " | " : "",
                                     s->choices[i]);
    } else if (s->type == P_BOOL) {
        snprintf(buf, n, "true | false");
    } else if (s->type == P_TABLE) {
        snprintf(buf, n, "a CSV file of z (m), u (m/s) or [[z, u], ...], z increasing");
    } else if (s->type == P_GRAINS) {
        snprintf(buf, n, "a list of {position, velocity[, diameter, density]}");
    } else {
        snprintf(buf, n, "%g to %g%s%s", s->min, s->max, s->unit[0] ? " " : "", s->unit);
    }
}

static const char *type_name(ParamType t)
{
    switch (t) {
    case P_NUMBER: return "a number";
    case P_INTEGER: return "a whole number";
    case P_BOOL: return "true or false";
    case P_CHOICE: return "one of the names";
    case P_VEC3: return "a list of 3 numbers";
    case P_DIST: return "a number or a distribution object";
    case P_GRAINS: return "a list of grain objects";
    case P_TABLE: return "a CSV file name or a list of [z, u] pairs";
    }
    return "?";
}

/* Reads a number within a parameter's limits; adds a message and returns -1 when it is not. */
static int limited_number(const ParamSpec *s, const char *what, const cJSON *v, double lo,
                          double *out, Diag *d)
{
    char got[80];
    describe_value(v, got, sizeof got);
    if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble) || v->valuedouble < lo ||
        v->valuedouble > s->max) {
        diag_add(d, s->key, "%s %s is out of range or not a number; allowed %g to %g %s (%s)",
                 what, v ? got : "(missing)", lo, s->max, s->unit, s->help);
        return -1;
    }
    *out = v->valuedouble;
    return 0;
}

static void store_distribution(const ParamSpec *s, const cJSON *v, Distribution *out, Diag *d)
{
    memset(out, 0, sizeof *out);
    if (cJSON_IsNumber(v)) {
        if (limited_number(s, "value", v, s->min, &out->value, d) == 0)
            out->mean = out->min = out->max = out->value;
        return;
    }
    const cJSON *kind = cJSON_GetObjectItemCaseSensitive(v, "distribution");
    if (!cJSON_IsObject(v) || !cJSON_IsString(kind)) {
        diag_add(d, s->key, "expected a number (%s) or {\"distribution\": \"uniform|normal|"
                 "lognormal\", ...}", s->unit);
        return;
    }
    for (const cJSON *c = v->child; c; c = c->next)
        if (strcmp(c->string, "distribution") && strcmp(c->string, "mean") &&
            strcmp(c->string, "std") && strcmp(c->string, "min") && strcmp(c->string, "max"))
            diag_add(d, s->key, "unknown field '%s' in the distribution; allowed distribution, "
                     "mean, std, min, max", c->string);
    out->kind = -1;
    for (int i = 1; distribution_choices[i]; i++)
        if (!strcmp(kind->valuestring, distribution_choices[i])) out->kind = i;
    if (out->kind < 0) {
        diag_add(d, s->key, "distribution \"%s\" is not allowed; allowed uniform | normal | "
                 "lognormal", kind->valuestring);
        return;
    }
    int bad = limited_number(s, "min", cJSON_GetObjectItemCaseSensitive(v, "min"), s->min,
                             &out->min, d);
    bad |= limited_number(s, "max", cJSON_GetObjectItemCaseSensitive(v, "max"), s->min,
                          &out->max, d);
    if (out->kind == DIST_UNIFORM) {
        out->mean = 0.5 * (out->min + out->max);
    } else {
        bad |= limited_number(s, "mean", cJSON_GetObjectItemCaseSensitive(v, "mean"), s->min,
                              &out->mean, d);
        bad |= limited_number(s, "std", cJSON_GetObjectItemCaseSensitive(v, "std"), 0, &out->std,
                              d);
    }
    if (!bad && !(out->min <= out->mean && out->mean <= out->max && out->min < out->max))
        diag_add(d, s->key, "needs min < max and min <= mean <= max (got min %g, mean %g, max %g "
                 "%s)", out->min, out->mean, out->max, s->unit);
}

/* Appends one sample of the fluid table; returns -1 (after a message) when it breaks the rules. */
static int table_push(const ParamSpec *s, Scene *scene, double z, double u, int row, Diag *d)
{
    if (!isfinite(z) || !isfinite(u) || z < 0 || fabs(u) > 20) {
        diag_add(d, s->key, "row %d: z = %g m, u = %g m/s: allowed z from 0 m up and u in -20 to "
                 "20 m/s, finite", row, z, u);
        return -1;
    }
    int n = scene->table_rows;
    if (n > 0 && !(z > scene->table_z[n - 1])) {
        diag_add(d, s->key, "row %d: z = %g m does not increase (the row before has %g m); "
                 "allowed: z strictly increasing", row, z, scene->table_z[n - 1]);
        return -1;
    }
    if (n % 256 == 0) {
        scene->table_z = realloc(scene->table_z, sizeof(double) * (size_t)(n + 256));
        scene->table_u = realloc(scene->table_u, sizeof(double) * (size_t)(n + 256));
    }
    scene->table_z[n] = z, scene->table_u[n] = u;
    scene->table_rows = n + 1;
    return 0;
}

/* The names a CSV header may give the speed column: ours, OpenFOAM's line sampling, common exports
 * (compared without case). */
static const char *const speed_columns[] = {"u", "u_x", "ux", "u_0", "u:0"};

/* Which CSV columns hold z and u, from the header's names: a column named z and one with a speed
 * name. Returns -1 (after a message naming the columns found) when the header names neither. */
static int table_columns(const ParamSpec *s, const char *name, char *header, int *zc, int *uc,
                         Diag *d)
{
    *zc = *uc = -1;
    char found[256] = "";
    int col = 0;
    for (char *tok = strtok(header, ", \t\r\n"); tok; tok = strtok(NULL, ", \t\r\n"), col++) {
        char low[32];
        snprintf(low, sizeof low, "%s", tok);
        for (char *p = low; *p; p++) *p = (char)tolower((unsigned char)*p);
        if (!strcmp(low, "z") && *zc < 0) *zc = col;
        for (size_t k = 0; k < sizeof speed_columns / sizeof *speed_columns; k++)
            if (!strcmp(low, speed_columns[k]) && *uc < 0) *uc = col;
        size_t used = strlen(found);
        snprintf(found + used, sizeof found - used, "%s%s", used ? ", " : "", tok);
    }
    if (*zc >= 0 && *uc >= 0) return 0;
    diag_add(d, s->key, "'%s' has columns %s; allowed: a column z (m) and a speed column named "
             "u, u_x, Ux, U_0 or U:0 (m/s), or no header (then z and u are the first two)", name,
             found);
    return -1;
}

/* Folder of the scene file being read: a relative fluid.table path is taken from there. */
static char scene_dir[4096] = "";

static void store_table(const ParamSpec *s, const cJSON *v, Scene *scene, Diag *d)
{
    free(scene->table_z), free(scene->table_u);
    scene->table_z = scene->table_u = NULL;
    scene->table_rows = 0;
    if (cJSON_IsArray(v)) {
        int row = 0;
        for (const cJSON *r = v->child; r; r = r->next, row++) {
            const cJSON *z = cJSON_GetArrayItem(r, 0), *u = cJSON_GetArrayItem(r, 1);
            if (!cJSON_IsArray(r) || cJSON_GetArraySize(r) != 2 || !cJSON_IsNumber(z) ||
                !cJSON_IsNumber(u)) {
                diag_add(d, s->key, "row %d is not a pair [z, u] of numbers (m, m/s)", row);
                return;
            }
            if (table_push(s, scene, z->valuedouble, u->valuedouble, row, d)) return;
        }
        return;
    }
    if (!cJSON_IsString(v)) {
        diag_add(d, s->key, "expected %s", type_name(P_TABLE));
        return;
    }
    /* SEDSIM_SANDBOX=1 (set by the job service): only a plain file name in the scene's folder,
     * opened without following a link, and only a regular file (not /dev/zero, not a FIFO) */
    const char *sandbox = getenv("SEDSIM_SANDBOX");
    bool boxed = sandbox && sandbox[0] && strcmp(sandbox, "0") != 0;
    const char *name = v->valuestring;
    if (boxed && (!name[0] || strchr(name, '/') || !strcmp(name, ".") || !strcmp(name, ".."))) {
        diag_add(d, s->key, "'%s': sandboxed (SEDSIM_SANDBOX=1), so allowed only the name of a "
                 "file in the run's folder: no '/', no '..', no absolute path", name);
        return;
    }
    char path[8200];
    if (name[0] != '/' && scene_dir[0]) snprintf(path, sizeof path, "%s/%s", scene_dir, name);
    else snprintf(path, sizeof path, "%s", name);
    FILE *f = NULL;
    if (boxed) {
        int fd = open(path, O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
        struct stat st;
        if (fd >= 0 && (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))) {
            close(fd);
            diag_add(d, s->key, "'%s' is not a regular file; allowed: a regular file in the "
                     "run's folder (sandboxed)", name);
            return;
        }
        if (fd >= 0 && !(f = fdopen(fd, "r"))) close(fd);
    } else f = fopen(path, "r");
    if (!f) {
        diag_add(d, s->key, "cannot open '%s': %s", path, strerror(errno));
        return;
    }
    char line[4096];
    int zc = 0, uc = 1, row = 0, lines = 0;
    while (fgets(line, sizeof line, f)) {
        char *p = line;
        while (*p == ' ' || *p == '\t') p++;
        if (*p == '#' || *p == '\n' || *p == '\r' || *p == '\0') continue;
        if (lines++ == 0 && !isdigit((unsigned char)*p) && *p != '-' && *p != '+' && *p != '.') {
            if (table_columns(s, v->valuestring, p, &zc, &uc, d)) break; /* the names line */
            continue;
        }
        double cols[64];
        int n = 0, bad_col = -1;
        char bad_text[32] = "";
        for (char *tok = strtok(p, ", \t\r\n"); tok && n < 64; tok = strtok(NULL, ", \t\r\n")) {
            char *end;
            cols[n++] = strtod(tok, &end);
            if (*end && bad_col < 0) bad_col = n - 1, snprintf(bad_text, sizeof bad_text, "%s", tok);
        }
        if (bad_col == zc || bad_col == uc) {
            diag_add(d, s->key, "'%s' row %d: '%s' is not a number; allowed: numbers, z in m and u "
                     "in m/s", v->valuestring, row, bad_text);
            break;
        }
        if (zc >= n || uc >= n) {
            diag_add(d, s->key, "'%s' row %d has %d columns; allowed: at least %d", v->valuestring,
                     row, n, (zc > uc ? zc : uc) + 1);
            break;
        }
        if (table_push(s, scene, cols[zc], cols[uc], row++, d)) break;
    }
    fclose(f);
}

static void store_grain_list(const ParamSpec *s, const cJSON *v, Scene *scene, Diag *d)
{
    if (!cJSON_IsArray(v)) {
        diag_add(d, s->key, "expected %s", type_name(P_GRAINS));
        return;
    }
    int n = cJSON_GetArraySize(v);
    free(scene->listed);
    scene->listed = n ? calloc((size_t)n, sizeof *scene->listed) : NULL;
    scene->n_listed = n;
    int k = 0;
    for (const cJSON *g = v->child; g; g = g->next, k++) {
        ListedGrain *lg = &scene->listed[k];
        const cJSON *pos = cJSON_GetObjectItemCaseSensitive(g, "position");
        const cJSON *vel = cJSON_GetObjectItemCaseSensitive(g, "velocity");
        for (int c = 0; c < 3; c++) {
            const cJSON *p = cJSON_GetArrayItem(pos, c), *u = cJSON_GetArrayItem(vel, c);
            if (!cJSON_IsArray(pos) || cJSON_GetArraySize(pos) != 3 || !cJSON_IsNumber(p) ||
                fabs(p->valuedouble) > 1e6) {
                diag_add(d, s->key, "grain %d: position must be 3 numbers in -1e6 to 1e6 m", k);
                break;
            }
            lg->position[c] = p->valuedouble;
            if (vel && (!cJSON_IsArray(vel) || cJSON_GetArraySize(vel) != 3 || !cJSON_IsNumber(u) ||
                        fabs(u->valuedouble) > 100)) {
                diag_add(d, s->key, "grain %d: velocity must be 3 numbers in -100 to 100 m/s", k);
                break;
            }
            lg->velocity[c] = vel ? u->valuedouble : 0.0;
        }
        const cJSON *dia = cJSON_GetObjectItemCaseSensitive(g, "diameter");
        const cJSON *den = cJSON_GetObjectItemCaseSensitive(g, "density");
        if (dia && (!cJSON_IsNumber(dia) || dia->valuedouble < 1e-6 || dia->valuedouble > 0.1))
            diag_add(d, s->key, "grain %d: diameter must be a number in 1e-06 to 0.1 m", k);
        else if (dia) lg->diameter = dia->valuedouble;
        if (den && (!cJSON_IsNumber(den) || den->valuedouble < 1 || den->valuedouble > 25000))
            diag_add(d, s->key, "grain %d: density must be a number in 1 to 25000 kg/m^3", k);
        else if (den) lg->density = den->valuedouble;
    }
}

/* Converts one JSON value into the scene field; adds a message naming key, value, allowed
 * range and unit when it does not fit. */
static void store_value(const ParamSpec *s, const cJSON *v, Scene *scene, Diag *d)
{
    char got[80], allowed[200];
    describe_value(v, got, sizeof got);
    range_text(s, allowed, sizeof allowed);
    const char *unit = s->unit[0] ? s->unit : "dimensionless";
    char *field = (char *)scene + s->offset;

    switch (s->type) {
    case P_NUMBER:
    case P_INTEGER: {
        if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble)) {
            diag_add(d, s->key, "expected %s (%s), got %s; allowed %s", type_name(s->type), unit,
                     got, allowed);
            return;
        }
        double x = v->valuedouble;
        if (s->type == P_INTEGER && x != floor(x)) {
            diag_add(d, s->key, "expected a whole number, got %s; allowed %s", got, allowed);
            return;
        }
        if (x < s->min || x > s->max) {
            diag_add(d, s->key, "value %s %s is out of range; allowed %s (%s)", got,
                     s->unit[0] ? s->unit : "", allowed, s->help);
            return;
        }
        if (s->type == P_INTEGER) *(int *)field = (int)x;
        else *(double *)field = x;
        return;
    }
    case P_BOOL:
        if (!cJSON_IsBool(v)) {
            diag_add(d, s->key, "expected true or false, got %s (%s)", got, s->help);
            return;
        }
        *(bool *)field = cJSON_IsTrue(v);
        return;
    case P_CHOICE:
        if (cJSON_IsString(v))
            for (int i = 0; s->choices[i]; i++)
                if (strcmp(v->valuestring, s->choices[i]) == 0) {
                    *(int *)field = i;
                    return;
                }
        diag_add(d, s->key, "value %s is not allowed; allowed %s", got, allowed);
        return;
    case P_DIST: store_distribution(s, v, (Distribution *)field, d); return;
    case P_GRAINS: store_grain_list(s, v, scene, d); return;
    case P_TABLE: store_table(s, v, scene, d); return;
    case P_VEC3: {
        if (!cJSON_IsArray(v) || cJSON_GetArraySize(v) != 3) {
            diag_add(d, s->key, "expected a list of 3 numbers (%s), got %s", unit, got);
            return;
        }
        double *out = (double *)field;
        for (int i = 0; i < 3; i++) {
            const cJSON *c = cJSON_GetArrayItem(v, i);
            if (!cJSON_IsNumber(c) || !isfinite(c->valuedouble) || c->valuedouble < s->min ||
                c->valuedouble > s->max) {
                diag_add(d, s->key, "component %d of %s is not a number in %s", i, got, allowed);
                return;
            }
            out[i] = c->valuedouble;
        }
        return;
    }
    }
}

/* A value given on the command line: JSON if it parses, else a bare word (a string). */
static cJSON *parse_cli_value(const char *text)
{
    cJSON *v = cJSON_Parse(text);
    if (v) return v;
    return cJSON_CreateString(text);
}

static void set_value(cJSON **values, const char *key, cJSON *v, Diag *d)
{
    const ParamSpec *s = find_spec(key);
    if (!s) {
        unknown_key(d, key);
        cJSON_Delete(v);
        return;
    }
    int i = (int)(s - param_table);
    cJSON_Delete(values[i]);
    values[i] = v;
}

/* Walks a scene file's object: leaves are parameters, objects are sections. */
static void walk(const cJSON *obj, const char *prefix, cJSON **values, Diag *d)
{
    for (const cJSON *c = obj->child; c; c = c->next) {
        char key[256];
        snprintf(key, sizeof key, "%s%s%s", prefix, prefix[0] ? "." : "", c->string);
        if (find_spec(key)) set_value(values, key, cJSON_Duplicate(c, 1), d);
        else if (cJSON_IsObject(c) && is_section(key)) walk(c, key, values, d);
        else if (is_section(key))
            diag_add(d, key, "is a section: expected an object of keys, got a value");
        else unknown_key(d, key);
    }
}

static char *read_file(const char *path, Diag *d)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        diag_add(d, "-", "cannot open scene file '%s': %s", path, strerror(errno));
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    if (n < 0 || n > (64L << 20)) {
        diag_add(d, "-", "scene file '%s' is not a readable file under 64 MiB", path);
        fclose(f);
        return NULL;
    }
    char *text = malloc((size_t)n + 1);
    size_t got = fread(text, 1, (size_t)n, f);
    fclose(f);
    text[got] = '\0';
    return text;
}

static void load_file(const char *path, cJSON **values, Diag *d)
{
    char *text = read_file(path, d);
    if (!text) return;
    const char *end = NULL;
    cJSON *root = cJSON_ParseWithOpts(text, &end, 1);
    if (!root) {
        int line = 1, col = 1;
        for (const char *p = text; end && p < end; p++) {
            if (*p == '\n') line++, col = 1;
            else col++;
        }
        diag_add(d, "-", "scene file '%s' is not valid JSON (line %d, column %d)", path, line, col);
    } else if (!cJSON_IsObject(root)) {
        diag_add(d, "-", "scene file '%s' must hold a JSON object of sections", path);
    } else {
        walk(root, "", values, d);
    }
    cJSON_Delete(root);
    free(text);
}

static void apply_overrides(int n, char *const *list, cJSON **values, Diag *d)
{
    for (int i = 0; i < n && list[i]; i++) {
        const char *eq = strchr(list[i], '=');
        if (!eq || eq == list[i]) {
            diag_add(d, list[i], "an override is written key.path=value");
            continue;
        }
        char key[256];
        snprintf(key, sizeof key, "%.*s", (int)(eq - list[i]), list[i]);
        set_value(values, key, parse_cli_value(eq + 1), d);
    }
}

/* Puts value v under the dotted key in a nested object. */
static void nest(cJSON *root, const char *key, cJSON *v)
{
    char buf[256];
    snprintf(buf, sizeof buf, "%s", key);
    cJSON *at = root;
    char *part = buf;
    for (char *dot; (dot = strchr(part, '.')); part = dot + 1) {
        *dot = '\0';
        cJSON *next = cJSON_GetObjectItemCaseSensitive(at, part);
        if (!next) next = cJSON_AddObjectToObject(at, part);
        at = next;
    }
    cJSON_AddItemToObject(at, part, v);
}

#include "scene_init.h"

int scene_load(Scene *scene, cJSON **resolved, const char *const *preset, const char *scene_path,
               int n_overrides, char *const *overrides, Diag *d)
{
    cJSON *values[sizeof param_table / sizeof param_table[0]];
    for (int i = 0; i < param_count; i++) values[i] = cJSON_Parse(param_table[i].default_json);

    int n_preset = 0;
    while (preset && preset[n_preset]) n_preset++;
    apply_overrides(n_preset, (char *const *)preset, values, d);
    if (scene_path) {
        load_file(scene_path, values, d);
        const char *slash = strrchr(scene_path, '/');
        if (slash) snprintf(scene_dir, sizeof scene_dir, "%.*s", (int)(slash - scene_path), scene_path);
        else snprintf(scene_dir, sizeof scene_dir, ".");
    }
    apply_overrides(n_overrides, overrides, values, d);

    memset(scene, 0, sizeof *scene);
    for (int i = 0; i < param_count; i++) store_value(&param_table[i], values[i], scene, d);
    scene->diameter = scene->diameter_dist.mean;
    scene->density = scene->density_dist.mean;
    if (d->count == 0) scene_check(scene, d);

    /* a table read from a file is stored with the scene as its numbers: the run can be redone */
    const ParamSpec *table = find_spec("fluid.table");
    if (scene->table_rows > 0 && cJSON_IsString(values[table - param_table])) {
        cJSON *pairs = cJSON_CreateArray();
        for (int k = 0; k < scene->table_rows; k++) {
            double row[2] = {scene->table_z[k], scene->table_u[k]};
            cJSON_AddItemToArray(pairs, cJSON_CreateDoubleArray(row, 2));
        }
        cJSON_Delete(values[table - param_table]);
        values[table - param_table] = pairs;
    }
    *resolved = cJSON_CreateObject();
    for (int i = 0; i < param_count; i++) nest(*resolved, param_table[i].key, values[i]);
    return d->count;
}

const char *choice_name(const char *key, int value)
{
    const ParamSpec *s = find_spec(key);
    return s && s->choices ? s->choices[value] : "?";
}

void params_print_help(FILE *out)
{
    fprintf(out, "Scene parameters (set in SCENE.json as nested objects, or as key.path=value):\n\n");
    for (int i = 0; i < param_count; i++) {
        const ParamSpec *s = &param_table[i];
        char allowed[200];
        range_text(s, allowed, sizeof allowed);
        fprintf(out, "  %-32s default %s; allowed %s\n      %s\n", s->key, s->default_json, allowed,
                s->help);
    }
}

static cJSON *schema_of(const ParamSpec *s)
{
    cJSON *p = cJSON_CreateObject();
    switch (s->type) {
    case P_NUMBER:
    case P_INTEGER:
        cJSON_AddStringToObject(p, "type", s->type == P_NUMBER ? "number" : "integer");
        cJSON_AddNumberToObject(p, "minimum", s->min);
        cJSON_AddNumberToObject(p, "maximum", s->max);
        break;
    case P_BOOL: cJSON_AddStringToObject(p, "type", "boolean"); break;
    case P_CHOICE: {
        cJSON_AddStringToObject(p, "type", "string");
        cJSON *e = cJSON_AddArrayToObject(p, "enum");
        for (int i = 0; s->choices[i]; i++) cJSON_AddItemToArray(e, cJSON_CreateString(s->choices[i]));
        break;
    }
    case P_DIST: {
        cJSON *any = cJSON_AddArrayToObject(p, "oneOf");
        cJSON *num = cJSON_CreateObject();
        cJSON_AddStringToObject(num, "type", "number");
        cJSON_AddNumberToObject(num, "minimum", s->min);
        cJSON_AddNumberToObject(num, "maximum", s->max);
        cJSON_AddItemToArray(any, num);
        cJSON *obj = cJSON_CreateObject();
        cJSON_AddStringToObject(obj, "type", "object");
        cJSON_AddFalseToObject(obj, "additionalProperties");
        cJSON *req = cJSON_AddArrayToObject(obj, "required");
        cJSON_AddItemToArray(req, cJSON_CreateString("distribution"));
        cJSON_AddItemToArray(req, cJSON_CreateString("min"));
        cJSON_AddItemToArray(req, cJSON_CreateString("max"));
        cJSON *props = cJSON_AddObjectToObject(obj, "properties");
        cJSON *kind = cJSON_AddObjectToObject(props, "distribution");
        cJSON *names = cJSON_AddArrayToObject(kind, "enum");
        for (int i = 1; distribution_choices[i]; i++)
            cJSON_AddItemToArray(names, cJSON_CreateString(distribution_choices[i]));
        const char *fields[] = {"mean", "std", "min", "max"};
        for (int i = 0; i < 4; i++) {
            cJSON *f = cJSON_AddObjectToObject(props, fields[i]);
            cJSON_AddStringToObject(f, "type", "number");
            cJSON_AddNumberToObject(f, "minimum", i == 1 ? 0 : s->min);
            cJSON_AddNumberToObject(f, "maximum", s->max);
        }
        cJSON_AddItemToArray(any, obj);
        break;
    }
    case P_TABLE: {
        cJSON *any = cJSON_AddArrayToObject(p, "oneOf");
        cJSON *file = cJSON_CreateObject();
        cJSON_AddStringToObject(file, "type", "string");
        cJSON_AddItemToArray(any, file);
        cJSON *pairs = cJSON_CreateObject();
        cJSON_AddStringToObject(pairs, "type", "array");
        cJSON *row = cJSON_AddObjectToObject(pairs, "items");
        cJSON_AddStringToObject(row, "type", "array");
        cJSON_AddNumberToObject(row, "minItems", 2);
        cJSON_AddNumberToObject(row, "maxItems", 2);
        cJSON_AddItemToArray(any, pairs);
        break;
    }
    case P_GRAINS: {
        cJSON_AddStringToObject(p, "type", "array");
        cJSON *items = cJSON_AddObjectToObject(p, "items");
        cJSON_AddStringToObject(items, "type", "object");
        cJSON *req = cJSON_AddArrayToObject(items, "required");
        cJSON_AddItemToArray(req, cJSON_CreateString("position"));
        break;
    }
    case P_VEC3: {
        cJSON_AddStringToObject(p, "type", "array");
        cJSON *items = cJSON_AddObjectToObject(p, "items");
        cJSON_AddStringToObject(items, "type", "number");
        cJSON_AddNumberToObject(items, "minimum", s->min);
        cJSON_AddNumberToObject(items, "maximum", s->max);
        cJSON_AddNumberToObject(p, "minItems", 3);
        cJSON_AddNumberToObject(p, "maxItems", 3);
        break;
    }
    }
    cJSON_AddItemToObject(p, "default", cJSON_Parse(s->default_json));
    cJSON_AddStringToObject(p, "x-unit", s->unit);
    cJSON_AddStringToObject(p, "description", s->help);
    return p;
}

void params_print_schema(FILE *out)
{
    cJSON *root = cJSON_CreateObject();
    cJSON_AddStringToObject(root, "$schema", "https://json-schema.org/draft/2020-12/schema");
    cJSON_AddStringToObject(root, "title", "sedsim scene");
    cJSON_AddStringToObject(root, "type", "object");
    cJSON_AddFalseToObject(root, "additionalProperties");
    cJSON *props = cJSON_AddObjectToObject(root, "properties");
    for (int i = 0; i < param_count; i++) {
        const ParamSpec *s = &param_table[i];
        char section[64];
        const char *dot = strchr(s->key, '.');
        snprintf(section, sizeof section, "%.*s", (int)(dot - s->key), s->key);
        cJSON *sec = cJSON_GetObjectItemCaseSensitive(props, section);
        if (!sec) {
            sec = cJSON_AddObjectToObject(props, section);
            cJSON_AddStringToObject(sec, "type", "object");
            cJSON_AddFalseToObject(sec, "additionalProperties");
            cJSON_AddObjectToObject(sec, "properties");
        }
        cJSON_AddItemToObject(cJSON_GetObjectItemCaseSensitive(sec, "properties"), dot + 1,
                              schema_of(s));
    }
    char *text = cJSON_Print(root);
    fprintf(out, "%s\n", text);
    free(text);
    cJSON_Delete(root);
}
