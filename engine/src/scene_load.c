/* scene_load.c: a scene from the table's defaults, a preset, a scene file (a JSON object of
 * sections) and the command line's key.path=value overrides, each value range-checked by its
 * table row; an unknown key gets the nearest one as a suggestion. */
#include "scene_load.h"

#include <cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "errors.h"
#include "params.h"
#include "profile_table.h"
#include "scene_init.h"

/* Folder of the scene file being read: a relative fluid.table path is taken from there. */
static char scene_dir[4096] = "";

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

static void store_grain_list(const ParamSpec *s, const cJSON *v, Scene *scene, Diag *d)
{
    if (!cJSON_IsArray(v)) {
        diag_add(d, s->key, "expected %s", param_type_name(P_GRAINS));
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
    param_range_text(s, allowed, sizeof allowed);
    const char *unit = s->unit[0] ? s->unit : "dimensionless";
    char *field = (char *)scene + s->offset;

    switch (s->type) {
    case P_NUMBER:
    case P_INTEGER: {
        if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble)) {
            diag_add(d, s->key, "expected %s (%s), got %s; allowed %s", param_type_name(s->type), unit,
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
    case P_TABLE: profile_table_read(s, v, scene, scene_dir, d); return;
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
    const ParamSpec *s = param_find(key);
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
        if (param_find(key)) set_value(values, key, cJSON_Duplicate(c, 1), d);
        else if (cJSON_IsObject(c) && param_is_section(key)) walk(c, key, values, d);
        else if (param_is_section(key))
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

int scene_load(Scene *scene, cJSON **resolved, const char *const *preset, const char *scene_path,
               int n_overrides, char *const *overrides, Diag *d)
{
    cJSON **values = malloc((size_t)param_count * sizeof *values);
    if (!values) die(EXIT_INTERNAL, "out of memory for the scene");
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
    const ParamSpec *table = param_find("fluid.table");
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
    free(values);
    return d->count;
}
