/* scene_init.h: checks across keys and the initial grains (scene.c). */
#ifndef SEDSIM_SCENE_INIT_H
#define SEDSIM_SCENE_INIT_H

#include "diag.h"
#include "grains.h"
#include "scene.h"

/* Checks that involve several keys; returns the number of messages added. */
int scene_check(const Scene *s, Diag *d);
/* Ids, diameters, densities, positions and velocities of the grains a scene starts with.
 * Returns the number of messages added (a region too small for the grains). */
int scene_place_grains(const Scene *s, Grains *g, Diag *d);
/* Diameter of the fixed grains of a rough bed, m. */
double bed_grain_size(const Scene *s);

#endif
