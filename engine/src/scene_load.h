/* scene_load.h: a scene built from the parameter table (params.h), a scene file and overrides. */
#ifndef SEDSIM_SCENE_LOAD_H
#define SEDSIM_SCENE_LOAD_H

#include "diag.h"
#include "scene.h"

typedef struct cJSON cJSON;

/* Builds a scene from the table's defaults, then `preset` (a NULL-terminated list of
 * "key.path=value" that changes defaults, or NULL), then the scene file (NULL for none), then
 * the command-line overrides ("key.path=value", the value as JSON or a bare word). Fills
 * `resolved` (caller frees with cJSON_Delete) with the full scene as JSON. Returns the number
 * of errors added to `d`; on errors the scene is not to be used. */
int scene_load(Scene *scene, cJSON **resolved, const char *const *preset, const char *scene_path,
               int n_overrides, char *const *overrides, Diag *d);

#endif
