#include "grains.h"

#include <stdlib.h>
#include <string.h>

#include "errors.h"

/* Every per-grain array with its element size, so that one loop serves alloc, grow and copy. */
#define GRAIN_FIELDS(g)                                                                          \
    {(void **)&(g)->id, sizeof *(g)->id}, {(void **)&(g)->x, sizeof(double)},                   \
        {(void **)&(g)->y, sizeof(double)}, {(void **)&(g)->z, sizeof(double)},                 \
        {(void **)&(g)->vx, sizeof(double)}, {(void **)&(g)->vy, sizeof(double)},               \
        {(void **)&(g)->vz, sizeof(double)}, {(void **)&(g)->image_x, sizeof(int32_t)},         \
        {(void **)&(g)->image_y, sizeof(int32_t)}, {(void **)&(g)->diameter, sizeof(double)},   \
        {(void **)&(g)->density, sizeof(double)}, {(void **)&(g)->radius, sizeof(double)},      \
        {(void **)&(g)->mass, sizeof(double)}, {(void **)&(g)->stokes_rate, sizeof(double)},    \
        {(void **)&(g)->quad_rate, sizeof(double)}, {(void **)&(g)->re_per_speed, sizeof(double)}, \
        {(void **)&(g)->lift_factor, sizeof(double)}, {(void **)&(g)->body_az, sizeof(double)}, \
        {(void **)&(g)->magnus_factor, sizeof(double)}, {(void **)&(g)->spin_rate, sizeof(double)}

typedef struct Field {
    void **ptr;
    size_t size;
} Field;

void grains_reserve(Grains *g, size_t capacity)
{
    if (capacity <= g->capacity) return;
    Field fields[] = {GRAIN_FIELDS(g)};
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) {
        void *p = realloc(*fields[k].ptr, capacity * fields[k].size);
        if (!p) die(EXIT_INTERNAL, "out of memory for %zu grains", capacity);
        memset((char *)p + g->capacity * fields[k].size, 0, (capacity - g->capacity) * fields[k].size);
        *fields[k].ptr = p;
    }
    g->capacity = capacity;
}

void grains_alloc(Grains *g, size_t n)
{
    memset(g, 0, sizeof *g);
    grains_reserve(g, n ? n : 1);
    g->n = g->n_own = n;
    g->constants_mask = SIZE_MAX;
}

void grains_copy(Grains *g, size_t to, size_t from)
{
    Field fields[] = {GRAIN_FIELDS(g)};
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) {
        char *base = *fields[k].ptr;
        memcpy(base + to * fields[k].size, base + from * fields[k].size, fields[k].size);
    }
}

void grains_free(Grains *g)
{
    Field fields[] = {GRAIN_FIELDS(g)};
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) free(*fields[k].ptr);
    memset(g, 0, sizeof *g);
}

void grains_reorder(Grains *g, const size_t *order, size_t n)
{
    size_t n_own = g->n_own;
    char *scratch = malloc(n_own * sizeof(double));
    if (!scratch) die(EXIT_INTERNAL, "out of memory reordering %zu grains", n_own);
    Field fields[] = {GRAIN_FIELDS(g)};
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) {
        const char *base = *fields[k].ptr;
        size_t size = fields[k].size, to = 0;
        for (size_t q = 0; q < n; q++)
            if (order[q] < n_own) memcpy(scratch + size * to++, base + size * order[q], size);
        memcpy(*fields[k].ptr, scratch, n_own * size);
    }
    free(scratch);
    g->n = n_own;
}
