/* neighbours.h: the neighbour list of the grains, found with linked cells, and the cells' order
 * the grains are stored in.
 *
 * The list holds each pair within contact distance plus the skin at the build, once, as
 * (owner, partner) with partner > owner or partner outside list_lo..list_hi-1, and with the
 * value of `moved` from which the pair may touch (check_at). Two grains d - (r_a + r_b) apart
 * beyond contact when last looked at, with `moved` then at m, cannot touch before `moved`
 * reaches m + (d - r_a - r_b) / 2 (each moved at most the growth of the bound since, less the
 * drift that all grains share, which leaves their distance as it is), so a step looks only at
 * the entries that are due, and sets their next check_at: far pairs are looked at every few
 * tens of steps, touching ones every step. The entries are held by when they are due: bucket b
 * holds those whose check_at lies in [b, b + 1) bucket widths (DUE_BUCKETS of them up to the
 * bound on the moves at which the grains are regrouped), so that a step reads only the buckets
 * up to `moved`'s, not the whole list; an entry due only beyond that bound is in none, since
 * the list is rebuilt first. The contact laws are collide.h's and contact.h's. */
#ifndef SEDSIM_NEIGHBOURS_H
#define SEDSIM_NEIGHBOURS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "grains.h"

typedef struct NeighbourList {
    double length[3];          /* box, m */
    bool periodic_x;           /* false in domain mode on several ranks: halos stand in */
    double skin;               /* m: the neighbour list holds pairs this much beyond contact */
    double reach;              /* largest contact distance plus the skin, m: the cell size */
    /* cells: grains sorted by cell (counting sort). The axis with the most cells varies
     * slowest, so that neighbouring cells lie close together in memory; in a slab of domain
     * mode on several ranks x does, so that the grains the neighbours copy lie at the ends. */
    long ncell[3], stride[3];
    int fast, mid, slow;       /* the axes: fast has stride 1; mid, slow the next two in turn */
    /* the index offsets of the rows (along the fast axis) of the cells around a cell, by
     * offset -1..1 along slow, then mid; and of those rows the ones that do not lie before the
     * cell (offset >= 0), in the same order */
    long row_offset[9], forward_offset[5];
    double origin_x, cells_per_length[3]; /* m; cells per metre along each axis */
    size_t cells_capacity, grains_capacity;
    uint32_t *cell_start;      /* 32 bits, like the list: the cells of a sparse scene outnumber
                                  its grains, and half the bytes keep more of them in the cache */
    long *cell_of;
    size_t *sorted;
    size_t cells_hold;         /* the cells list these first grains as they are stored, or SIZE_MAX */
    /* the halo copies' own cells (domain mode on several ranks, see neighbours_build): halo_sorted[]
     * lists them by cell, halo_start[k] where cell k's begin; halo_cell: scratch */
    uint32_t *halo_start;
    size_t *halo_sorted;
    long *halo_cell;
    size_t halo_cells_capacity, halo_capacity;
    /* the list of grains list_lo..list_hi-1, held in buckets by when each entry is due (see
     * above) */
    bool list_valid;
    size_t list_lo, list_hi;
    struct DueBucket *bucket;
    double buckets_per_length;         /* 1/m: DUE_BUCKETS over the regroup bound */
    /* scratch: this step's due entries, their grains, and their gaps (squared distance minus
     * squared contact distance) */
    size_t due_capacity;
    uint32_t *due_owner, *due_partner;
    double *gap;
    double moved;              /* m: bound on how far any grain moved since the regroup */
    /* scratch for the list build: a batch's candidate pairs (candidate_owner[q], candidate[q]),
     * and their squared distances (m^2) */
    size_t candidates_capacity;
    uint32_t *candidate_owner, *candidate;
    double *candidate_distance2;
    /* this step's touching pairs (neighbours_touching), in the order they were found */
    uint32_t *touch_owner, *touch_partner;
    size_t touching, touching_capacity;
    long rebuilds;
} NeighbourList;

/* skin: m beyond contact (0: the default, 0.4 of the largest diameter); length: the box. */
void neighbours_init(NeighbourList *nl, const double length[3], double skin,
                     double largest_diameter);
void neighbours_free(NeighbourList *nl);

/* Builds the list of grains lo..hi-1 (every grain held, own and halo copies, is a partner) if
 * it is marked invalid or the range changed. x_lo, x_hi: the x range the cells cover (the
 * whole box when periodic_x). */
void neighbours_prepare(NeighbourList *nl, const Grains *g, size_t lo, size_t hi, double x_lo,
                        double x_hi);
/* The pairs of the list that touch now: the due entries are looked at and filed again, and the
 * touching ones left in touch_owner[k], touch_partner[k], k < touching. Returns how many. */
size_t neighbours_touching(NeighbourList *nl, const Grains *g);

/* listed[k] for each grain first + k of first..n-1: whether the list names it as a partner. */
void neighbours_mark_partners(const NeighbourList *nl, size_t first, size_t n,
                              unsigned char *listed);

/* Adds a step's farthest move (m) of any grain to the bound on how far every grain moved since
 * the regroup. The move may be taken less a drift that is the same for every grain in that
 * step (AdvanceResult.max_step): two grains then come closer by at most twice the bound, as
 * before, while a flow that carries all grains along rebuilds the list only as its grains
 * move apart from the drift. Returns true when the grains are due to be regrouped and the list
 * rebuilt: once two grains may have come a skin closer. */
bool neighbours_moved(NeighbourList *nl, double farthest_move);

/* Marks the list invalid; with `sort`, also stores the own grains in cell order, so that
 * neighbours sit together in memory (dropping the halo copies: refresh them afterwards). */
void neighbours_regroup(NeighbourList *nl, Grains *g, double x_lo, double x_hi, bool sort);

#endif
