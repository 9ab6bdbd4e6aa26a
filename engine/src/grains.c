#include "grains.h"

#include <stdlib.h>
#include <string.h>

#include "errors.h"

static void *alloc_field(size_t n, size_t size)
{
    void *p = calloc(n ? n : 1, size);
    if (!p) die(EXIT_INTERNAL, "out of memory for %zu grains", n);
    return p;
}

void grains_alloc(Grains *g, size_t n)
{
    memset(g, 0, sizeof *g);
    g->n = n;
    g->id = alloc_field(n, sizeof *g->id);
    g->image_x = alloc_field(n, sizeof *g->image_x);
    g->image_y = alloc_field(n, sizeof *g->image_y);
    double **fields[] = {&g->x, &g->y, &g->z, &g->vx, &g->vy, &g->vz, &g->diameter, &g->density,
                         &g->radius, &g->mass, &g->stokes_rate, &g->quad_rate, &g->re_per_speed,
                         &g->lift_factor, &g->body_az};
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++)
        *fields[k] = alloc_field(n, sizeof(double));
}

void grains_free(Grains *g)
{
    free(g->id);
    free(g->image_x);
    free(g->image_y);
    double *fields[] = {g->x, g->y, g->z, g->vx, g->vy, g->vz, g->diameter, g->density,
                        g->radius, g->mass, g->stokes_rate, g->quad_rate, g->re_per_speed,
                        g->lift_factor, g->body_az};
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) free(fields[k]);
    memset(g, 0, sizeof *g);
}
