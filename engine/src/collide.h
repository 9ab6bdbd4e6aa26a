/* collide.h: grain-grain collisions, found with linked cells or by checking all pairs.
 *
 * All impulses (or soft-contact kicks) of a step are computed from the state after the
 * advance, each pair in the order lower id first, and each grain sums its partners' shares in
 * partner-id order. So the result does not depend on how grains are stored or split over ranks:
 * serial, replicated and domain runs agree to round-off, and cells and all-pairs agree exactly. */
#ifndef SEDSIM_COLLIDE_H
#define SEDSIM_COLLIDE_H

#include <stdbool.h>
#include <stddef.h>

#include "grains.h"
#include "scene.h"

typedef struct Collider {
    int model;                 /* enum CollisionModel */
    int search;                /* enum CollisionSearch */
    double restitution;
    double stiffness;          /* N/m (soft) */
    double damping_ratio;      /* zeta of the dashpot that gives the restitution (soft) */
    double dt;
    double length[3];          /* box, m */
    bool periodic_x;           /* false in domain mode on several ranks: halos stand in */
    double reach;              /* largest contact distance, m: the cell size */
    /* cells: grains sorted by cell (counting sort, rebuilt each step) */
    long ncell[3];
    double origin_x, cell_size[3];
    size_t cells_capacity, grains_capacity, dv_capacity;
    long *cell_start, *cell_of;
    size_t *sorted;
    double *dvx, *dvy, *dvz;
    /* what the last step found */
    long contacts;
    double max_overlap;        /* m */
} Collider;

void collider_init(Collider *c, const Scene *s, double largest_diameter);
void collider_free(Collider *c);

/* Shortest duration of a soft contact between the lightest grains, s (INFINITY if not soft). */
double soft_contact_time(const Collider *c, double smallest_mass);

/* Applies this step's collisions to grains 0..g->n_own-1, with grains n_own..n-1 as halo
 * partners. x_lo, x_hi: the x range the cells cover (the whole box when periodic_x). */
void collide_grains(Collider *c, Grains *g, double x_lo, double x_hi);

/* Stores the own grains in the order of the cells of the last collide_grains (cells search
 * only), so that neighbours sit together in memory. Drops the halo copies. */
void collider_sort_grains(const Collider *c, Grains *g);

#endif
