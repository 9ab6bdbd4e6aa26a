/* scene.c: checks that involve several keys, and the grains a scene starts with. */
#include "scene.h"

#include <math.h>

#include "diag.h"
#include "grains.h"
#include "params.h"

int scene_check(const Scene *s, Diag *d);
void scene_place_grains(const Scene *s, Grains *g);

int scene_check(const Scene *s, Diag *d)
{
    int before = d->count;
    if (s->profile == PROFILE_LOG && s->shear_velocity <= 0.0 &&
        (s->drag != DRAG_NONE || s->lift))
        diag_add(d, "fluid.shear_velocity", "value 0 m/s gives no flow under fluid.profile=log; "
                 "allowed above 0 to 2 m/s (river beds: about 0.01 to 0.2 m/s)");
    if (s->profile == PROFILE_LOG && s->roughness / 30.0 >= s->depth)
        diag_add(d, "fluid.roughness", "value %g m is too rough for fluid.depth = %g m; allowed "
                 "below 30 x depth", s->roughness, s->depth);
    double steps = s->duration / s->dt;
    if (steps > 2e9)
        diag_add(d, "time.dt", "value %g s with time.duration = %g s needs %.3g steps; allowed at "
                 "most 2e9 steps (use a longer dt or a shorter duration)", s->dt, s->duration, steps);
    if (s->count == 1) {
        double r = 0.5 * s->diameter;
        if (s->bed_kind == BED_FLAT && s->initial_position[2] < r)
            diag_add(d, "initial.position", "z = %g m puts the grain into the bed; allowed from its "
                     "radius %g m up", s->initial_position[2], r);
    } else {
        diag_add(d, "particles.count", "value %d: several grains need collisions and placement, "
                 "which this engine does not have yet; allowed 1 to 1", s->count);
    }
    return d->count - before;
}

void scene_place_grains(const Scene *s, Grains *g)
{
    for (size_t i = 0; i < g->n; i++) {
        g->id[i] = (int64_t)i;
        g->diameter[i] = s->diameter;
        g->density[i] = s->density;
        g->x[i] = s->initial_position[0];
        g->y[i] = s->initial_position[1];
        g->z[i] = s->initial_position[2];
        g->vx[i] = s->initial_velocity[0];
        g->vy[i] = s->initial_velocity[1];
        g->vz[i] = s->initial_velocity[2];
    }
}
