#include "grains.h"

#include <stdbool.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

#include "errors.h"

/* Every per-grain array with its element size and whether it holds a force constant, so that
 * one loop serves alloc, grow, copy and reorder. */
#define FIELD_ENTRY(type, name, flags) {(void **)&(g)->name, sizeof *(g)->name, ((flags) & GF_CONSTANT) != 0},
#define FIELDS_OF_G {GRAIN_FIELDS(FIELD_ENTRY)} /* of the Grains *g in scope */

typedef struct Field {
    void **ptr;
    size_t size;
    bool constant;
} Field;

static void empty_memory(ContactMemory *m, size_t n)
{
    for (size_t k = 0; k < n; k++) m[k] = CONTACT_MEMORY_EMPTY;
}

/* One grain's entries in use from `from` to `into` (an empty grain's; NULL: nowhere), leaving
 * `from` empty. */
static void move_memory(ContactMemory *into, ContactMemory *from)
{
    for (int k = 0; k < CONTACT_MEMORY && !contact_memory_empty(&from[k]); k++) {
        if (into) into[k] = from[k];
        from[k] = CONTACT_MEMORY_EMPTY;
    }
}

/* Room of `bytes`, in 2 MiB pages where it spans one or more and the system gives them on
 * request (else the usual pages): the grains' fields, streamed through every step, and the
 * contact memory (640 bytes a grain, read at a few grains a step, scattered) then cost one
 * page-table walk per 2 MiB, not per 4 KiB. Freed with free(). */
static void *huge_alloc(size_t bytes)
{
    const size_t huge = (size_t)2 << 20;
    if (bytes < huge) return malloc(bytes);
    const size_t pages = (bytes + huge - 1) / huge * huge;
    void *p = NULL;
    if (posix_memalign(&p, huge, pages) != 0) return NULL;
#ifdef MADV_HUGEPAGE
    madvise(p, pages, MADV_HUGEPAGE); /* a hint: where refused, the pages are the usual ones */
#endif
    return p;
}

static ContactMemory *memory_alloc(size_t n)
{
    return huge_alloc(n * CONTACT_MEMORY * sizeof(ContactMemory));
}

void grains_enable_memory(Grains *g)
{
    if (g->memory) return;
    g->memory = memory_alloc(g->capacity);
    if (!g->memory) die(EXIT_INTERNAL, "out of memory for %zu grains' contacts", g->capacity);
    empty_memory(g->memory, g->capacity * CONTACT_MEMORY);
}

void grains_forget_contacts(Grains *g, size_t from, size_t to)
{
    if (g->memory && to > from) empty_memory(g->memory + CONTACT_MEMORY * from, CONTACT_MEMORY * (to - from));
}

void grains_vx_range(const Grains *g, size_t lo, size_t hi, double *vx_max, double *vx_min)
{
    const double *vx = g->vx + lo;
    const size_t n = hi > lo ? hi - lo : 0;
    double most = -INFINITY, least = INFINITY;
#pragma omp simd reduction(max : most) reduction(min : least)
    for (size_t j = 0; j < n; j++) {
        most = vx[j] > most ? vx[j] : most;
        least = vx[j] < least ? vx[j] : least;
    }
    *vx_max = most, *vx_min = least;
}

void grains_reserve(Grains *g, size_t capacity)
{
    if (capacity <= g->capacity) return;
    /* a quarter more than asked once there are grains: each growth copies every field */
    if (g->capacity) capacity += capacity / 4;
    free(g->field_spare); /* made again at the next reorder, at the new size */
    g->field_spare = NULL;
    if (g->memory) {
        free(g->memory_spare); /* made again at the next reorder, at the new size */
        g->memory_spare = NULL;
        ContactMemory *m = memory_alloc(capacity);
        if (!m) die(EXIT_INTERNAL, "out of memory for %zu grains' contacts", capacity);
        memcpy(m, g->memory, g->capacity * CONTACT_MEMORY * sizeof *m);
        free(g->memory);
        empty_memory(m + g->capacity * CONTACT_MEMORY, (capacity - g->capacity) * CONTACT_MEMORY);
        g->memory = m;
    }
    Field fields[] = FIELDS_OF_G;
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) {
        char *p = huge_alloc(capacity * fields[k].size);
        if (!p) die(EXIT_INTERNAL, "out of memory for %zu grains", capacity);
        const size_t kept = g->capacity * fields[k].size;
        if (kept) memcpy(p, *fields[k].ptr, kept);
        memset(p + kept, 0, capacity * fields[k].size - kept);
        free(*fields[k].ptr);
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
    if (g->memory)
        memcpy(g->memory + to * CONTACT_MEMORY, g->memory + from * CONTACT_MEMORY,
               CONTACT_MEMORY * sizeof *g->memory);
    Field fields[] = FIELDS_OF_G;
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) {
        char *base = *fields[k].ptr;
        memcpy(base + to * fields[k].size, base + from * fields[k].size, fields[k].size);
    }
}

void grains_free(Grains *g)
{
    Field fields[] = FIELDS_OF_G;
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) free(*fields[k].ptr);
    free(g->memory);
    free(g->memory_spare);
    free(g->field_spare);
    memset(g, 0, sizeof *g);
}

/* into[to++] = from[order[q]] for each q < n whose order[q] names an own grain (all of them:
 * `all_own`, a copy with no test), for a field of `type`. */
#define GATHER_OWN(type, into, from, order, n, n_own, all_own)                                  \
    do {                                                                                         \
        type *restrict into_ = (type *)(into);                                                   \
        const type *restrict from_ = (const type *)(from);                                       \
        if (all_own)                                                                             \
            for (size_t q = 0; q < (n); q++) into_[q] = from_[(order)[q]];                       \
        else                                                                                     \
            for (size_t q = 0, to = 0; q < (n); q++)                                             \
                if ((order)[q] < (n_own)) into_[to++] = from_[(order)[q]];                       \
    } while (0)

void grains_reorder(Grains *g, const size_t *order, size_t n)
{
    size_t n_own = g->n_own;
    if (!g->field_spare) g->field_spare = huge_alloc(g->capacity * sizeof(uint64_t));
    if (!g->field_spare) die(EXIT_INTERNAL, "out of memory reordering %zu grains", n_own);
    bool all_own = n == n_own; /* the regroup's order: the own grains alone */
    for (size_t q = 0; q < n && all_own; q++) all_own = order[q] < n_own;
    Field fields[] = FIELDS_OF_G;
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) {
        /* alike grains read their constants from slot 0 and every slot holds the same */
        if (fields[k].constant && g->constants_mask == 0) continue;
        void *into = g->field_spare;
        if (fields[k].size == sizeof(uint64_t)) { /* into the spare, which takes its place */
            GATHER_OWN(uint64_t, into, *fields[k].ptr, order, n, n_own, all_own);
            g->field_spare = *fields[k].ptr;
            *fields[k].ptr = into;
        } else { /* a 4-byte field: through the spare, and copied back */
            GATHER_OWN(uint32_t, into, *fields[k].ptr, order, n, n_own, all_own);
            memcpy(*fields[k].ptr, into, n_own * fields[k].size);
        }
    }
    if (g->memory) { /* into the spare, which then takes the place of the memory */
        if (!g->memory_spare) {
            g->memory_spare = memory_alloc(g->capacity);
            if (!g->memory_spare) die(EXIT_INTERNAL, "out of memory reordering %zu grains", n_own);
            empty_memory(g->memory_spare, g->capacity * CONTACT_MEMORY);
        }
        /* each grain's entries in use move, and are emptied behind them, so that the old
         * memory is a spare with every entry empty; the slots past the own grains too */
        ContactMemory *into = g->memory_spare;
        size_t to = 0;
        for (size_t q = 0; q < n; q++)
            if (order[q] < n_own)
                move_memory(into + CONTACT_MEMORY * to++, g->memory + CONTACT_MEMORY * order[q]);
        for (size_t i = n_own; i < g->capacity; i++) move_memory(NULL, g->memory + CONTACT_MEMORY * i);
        g->memory_spare = g->memory;
        g->memory = into;
    }
    g->n = n_own;
}
