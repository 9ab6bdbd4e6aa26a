/* collide.h: grain-grain collisions, found with the neighbour list (neighbours.h) or by
 * checking all pairs, each touching pair handed to its contact law's evaluator (the list of
 * laws is CONTACT_LAWS in contact.h).
 *
 * The contacts of a step are found from the state at its start, each pair worked out lower id
 * first. Soft contacts' kicks are computed from that state, and each grain sums its partners'
 * shares in partner-id order; hard-sphere pairs are resolved by impulses.h (lone pairs at
 * once, clusters pair by pair in id order). So the result does not depend on how grains are
 * stored or split over ranks: serial, replicated and domain runs agree to round-off, and cells
 * and all-pairs agree exactly. The contact laws themselves are contact.h's. */
#ifndef SEDSIM_COLLIDE_H
#define SEDSIM_COLLIDE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "contact.h"
#include "grains.h"
#include "impulses.h"
#include "neighbours.h"
#include "scene.h"

typedef struct Collider {
    int model;                 /* enum CollisionModel */
    int search;                /* enum CollisionSearch */
    ContactLaw law;            /* the contact law's constants */
    /* hard spheres: this step's touching pairs, and their resolution */
    Touch *touch;
    size_t touches, touch_capacity;
    struct Impulses *impulses;
    int64_t step;              /* collide_step's count: soft contacts' memories are stamped with it */
    NeighbourList list;        /* the cells search's pairs (neighbours.h) */
    /* this step's grains, step_lo..step_hi-1 (collider_begin_step), and their kicks: each
     * grain's share of each contact, kept with the chunk of KICK_CHUNK grains (from step_lo
     * on) it falls in (collider_apply_kicks sums them per grain, in partner-id order, one chunk
     * at a time) */
    size_t step_lo, step_hi, chunks_capacity;
    struct ChunkKicks *chunk;
    size_t batch_capacity;
    struct PairKick *batch;    /* scratch: the shares of the grains being advanced, by grain */
    /* what the collisions found so far: touching (grain, partner) pairs summed over steps (each
     * pair is seen from both grains), and the deepest overlap, m */
    long contacts_total;
    double max_overlap_seen;
} Collider;

void collider_init(Collider *c, const Scene *s, double largest_diameter);
void collider_free(Collider *c);

/* Duration of an undamped soft contact between the lightest grains, pi sqrt(m_eff / k), s
 * (INFINITY if not soft): no damped contact lasts longer, the clipped ones somewhat less. */
double soft_contact_time(const Collider *c, double smallest_mass);

/* The kicks are gathered per chunk of this many grains (see Collider.chunk). */
enum { KICK_CHUNK = 512 };

/* Builds the neighbour list of grains lo..hi-1 if it is due (cells search; see below). */
void collider_prepare(Collider *c, const Grains *g, size_t lo, size_t hi, double x_lo, double x_hi);
/* Prepares this step's collisions of grains lo..hi-1 (every grain held, own and halo copies,
 * is a partner). x_lo, x_hi: the x range the cells cover (the whole box when periodic_x). The
 * cells search keeps a neighbour list (pairs within contact distance plus the skin), rebuilt
 * when it is marked invalid or the range changes. */
void collider_begin_step(Collider *c, const Grains *g, size_t lo, size_t hi, double x_lo,
                         double x_hi);
/* Finds the contacts of this step among the grains of collider_begin_step and records each
 * grain's share, from the state at the start of the step: no grain may have been advanced. */
void collide_step(Collider *c, const Grains *g);
/* Adds the kicks recorded for grains lo..hi-1 (those of collider_begin_step) to their
 * velocities. */
void collider_apply_kicks(Collider *c, Grains *g, size_t lo, size_t hi);

/* Adds a step's farthest move (m) of any grain to the bound on how far every grain moved since
 * the regroup. The move may be taken less a drift that is the same for every grain in that
 * step (AdvanceResult.max_step): two grains then come closer by at most twice the bound, as
 * before, while a flow that carries all grains along rebuilds the list only as its grains
 * move apart from the drift. Returns true when the grains are due to be regrouped and the list
 * rebuilt: once two grains may have come a skin closer. */
bool collider_moved(Collider *c, double farthest_move);

/* Stores the own grains in cell order, so that neighbours sit together in memory, and marks
 * the neighbour list invalid. Drops the halo copies (refresh them afterwards). */
void collider_sort_grains(Collider *c, Grains *g, double x_lo, double x_hi);

#endif
