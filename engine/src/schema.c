/* schema.c: the parameter table for people and programs: sedsim --help and --schema (JSON
 * Schema with units). */
#include "schema.h"

#include <cJSON.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "params.h"

void params_print_help(FILE *out)
{
    fprintf(out, "Scene parameters (set in SCENE.json as nested objects, or as key.path=value):\n\n");
    for (int i = 0; i < param_count; i++) {
        const ParamSpec *s = &param_table[i];
        char allowed[200];
        param_range_text(s, allowed, sizeof allowed);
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
