/* params.h: the one table of every scene parameter (name, type, unit, default, limits, help).
 *
 * Parsing a scene file and command-line overrides with their range checks (scene_load.h), the
 * u(z) table (profile_table.h), `sedsim --help` and `sedsim --schema` (schema.h) all read this
 * table; nothing else lists the parameters. */
#ifndef SEDSIM_PARAMS_H
#define SEDSIM_PARAMS_H

#include <stdbool.h>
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

/* The row of a key ("fluid.depth"), or NULL. */
const ParamSpec *param_find(const char *key);
/* Whether `prefix` is a section (a.b) above some key. */
bool param_is_section(const char *prefix);
/* What a row allows, as the messages, --help and the page word it ("0 to 1 m"). */
void param_range_text(const ParamSpec *s, char *buf, size_t n);
/* What a value of the type is, in words ("a list of 3 numbers"). */
const char *param_type_name(ParamType t);
/* The names of a P_DIST's distributions, index = enum DistributionKind, NULL-terminated. */
extern const char *const distribution_choices[];

/* The choice name of an enum value, e.g. choice_name("forces.drag", DRAG_STOKES). */
const char *choice_name(const char *key, int value);

#endif
