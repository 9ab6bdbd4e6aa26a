/* decomposition.h: how the grains are split over the ranks and what the ranks send each other
 * about them: the replicated mode's shares and gathered state, the domain mode's slabs, halos
 * and migrations. Each message packs the fields that grains.h's table marks for it; comm.h
 * carries the bytes. */
#ifndef SEDSIM_DECOMPOSITION_H
#define SEDSIM_DECOMPOSITION_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "grains.h"

/* Share of grains [*lo, *hi) that rank r advances when n grains are split over the ranks. */
void decomp_share(size_t n, int rank, size_t *lo, size_t *hi);

/* Replicated mode: every rank advanced its share; afterwards every rank holds all grains. */
void decomp_allgather_state(Grains *g);

/* Replicated mode, before the grains are re-sorted and the shares change: every rank's
 * share's contact memory (when the grains keep one), on every rank, so that a grain's
 * tangential springs go with it to the rank that advances it next. Only the contacts kept in
 * the collider's latest step `step` travel (older ones have ended); the memory of the grains
 * outside this rank's share is replaced by their rank's. */
void decomp_allgather_memory(Grains *g, int64_t step);

/* Domain mode: rank r owns the slab [r Lx / P, (r + 1) Lx / P) of the box in x. */
typedef struct Slab {
    double lo, hi;     /* m */
    double length_x;   /* m, the box */
    double halo;       /* m: grains this close to a slab face are copied to the neighbour */
} Slab;

/* Wraps own grains into the periodic box, then sends those that left the slab to the neighbour
 * that owns them. Returns the index of the first arrival (arrivals are g->n_own - that index;
 * their force constants are to be derived). Halo copies are dropped. */
size_t decomp_migrate(Grains *g, const Slab *slab);
/* Appends copies of the neighbours' grains within `halo` of this slab (x shifted across the
 * periodic boundary) after the own grains. */
void decomp_exchange_halo(Grains *g, const Slab *slab);
/* Starts sending the current positions and velocities of the same grains as the last
 * decomp_exchange_halo (between neighbour-list rebuilds); decomp_refresh_halo_finish waits for
 * the neighbours' and writes them into the same halo slots, or drops them (keep false: the
 * grains are about to migrate). Other messages may pass in between (the step's checks). */
void decomp_refresh_halo_start(const Grains *g, const Slab *slab);
void decomp_refresh_halo_finish(Grains *g, bool keep);
/* After the neighbour list's build that follows decomp_exchange_halo (every rank at once): the
 * refreshes until the next exchange carry only the halo copies the list names (listed[k] for
 * halo slot n_own + k), the others keeping the exchange's state: a copy the list does not name
 * cannot touch an own grain before the next exchange. */
void decomp_trim_halo(const Grains *g, const unsigned char *listed);
/* Room for decomp_trim_halo's `listed`: one byte per halo copy of g, kept between calls. */
unsigned char *decomp_halo_marks(const Grains *g);
/* Gathers every rank's own grains to rank 0 into `all` (indexed by id; rank 0 only) and checks
 * that each id arrives exactly once. */
void decomp_gather_grains(const Grains *g, Grains *all);

/* Frees the exchange buffers. */
void decomp_free(void);

#endif
