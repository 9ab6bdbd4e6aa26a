/* params.h: the one table of every scene parameter (name, type, unit, default, limits, help).
 *
 * Parsing a scene file, command-line overrides, range checks, `sedsim --help` and
 * `sedsim --schema` (JSON Schema with units) all read this table; nothing else lists the
 * parameters. */
#ifndef SEDSIM_PARAMS_H
#define SEDSIM_PARAMS_H

#include <stddef.h>

#include "diag.h"
#include "scene.h"

/* P_DIST: a number, or {"distribution": "uniform|normal|lognormal", "mean", "std", "min",
 * "max"} (limits apply to every value); P_GRAINS: the list of initial.grains; P_TABLE: u(z)
 * as a CSV file name or a list of [z, u] pairs. */
typedef enum { P_NUMBER, P_INTEGER, P_BOOL, P_CHOICE, P_VEC3, P_DIST, P_GRAINS, P_TABLE } ParamType;

typedef struct ParamSpec {
    const char *key;              /* dotted path, e.g. "particles.diameter" */
    ParamType type;
    const char *unit;             /* SI unit, "" when dimensionless */
    const char *default_json;     /* default as JSON text */
    double min, max;              /* inclusive limits (numbers, integers, each vector component) */
    const char *const *choices;   /* P_CHOICE: NULL-terminated list, index = enum value */
    size_t offset;                /* where the value lives in Scene */
    const char *help;
} ParamSpec;

extern const ParamSpec param_table[];
extern const int param_count;

typedef struct cJSON cJSON;

/* Builds a scene from the table's defaults, then `preset` (a NULL-terminated list of
 * "key.path=value" that changes defaults, or NULL), then the scene file (NULL for none), then
 * the command-line overrides ("key.path=value", the value as JSON or a bare word). Fills
 * `resolved` (caller frees with cJSON_Delete) with the full scene as JSON. Returns the number
 * of errors added to `d`; on errors the scene is not to be used. */
int scene_load(Scene *scene, cJSON **resolved, const char *const *preset, const char *scene_path,
               int n_overrides, char *const *overrides, Diag *d);

void params_print_help(FILE *out);
void params_print_schema(FILE *out);

/* The choice name of an enum value, e.g. choice_name("forces.drag", DRAG_STOKES). */
const char *choice_name(const char *key, int value);

#endif
