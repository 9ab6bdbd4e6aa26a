/* impulses.h: the hard-sphere contacts of a step, resolved so that no energy appears.
 *
 * The pairs touching at the start of a step are given. A pair whose two grains touch nothing
 * else gets its impulse from the state at the start of the step (hard_impulse, once). The
 * other pairs form clusters (grains linked by touching pairs): their impulses are applied one
 * pair at a time, each from the velocities the earlier ones left, in the order of the pairs'
 * ids (lower id, then higher), sweep after sweep until no pair of the cluster approaches (or
 * IMPULSE_SWEEPS). Each impulse with e <= 1 and beta0 <= 1 takes energy or leaves it, so the
 * kinetic energy never rises, however many grains touch at once.
 *
 * A cluster's result depends only on its pairs and its grains' state, never on which rank
 * holds them: a cluster that reaches a grain this rank does not advance (a halo copy, or
 * another rank's share) is sent to every rank (comm_allgather_doubles), which resolves every
 * such cluster alike and keeps what its own grains get. A rank always lists every pair of its
 * own grains, so the gathered pairs hold each such cluster whole. */
#ifndef SEDSIM_IMPULSES_H
#define SEDSIM_IMPULSES_H

#include <stddef.h>
#include <stdint.h>

#include "contact.h"
#include "grains.h"

enum { IMPULSE_SWEEPS = 200 };

/* Two grains touching at the start of the step, lower id first. */
typedef struct Touch {
    uint32_t lo, hi;   /* grain indices: lo has the lower id */
    double n[3];       /* unit normal from lo to hi */
} Touch;

/* A grain's change of velocity (m/s) and of angular velocity (rad/s) from its contacts. */
typedef struct Kick {
    uint32_t grain;
    int64_t partner;   /* the partner's id for a lone pair, -1 for a cluster */
    double dv[3], dw[3];
} Kick;

typedef struct Impulses Impulses;

Impulses *impulses_new(void);
void impulses_free(Impulses *im);
/* Resolves the touching pairs t[0..n) of grains held in g (grains lo..hi-1 advanced here);
 * every rank calls it in the same step when several run. Returns the kicks of grains lo..hi-1
 * (*count of them, valid until the next call). */
const Kick *impulses_resolve(Impulses *im, const ContactLaw *law, const Grains *g,
                             const Touch *t, size_t n, size_t lo, size_t hi, size_t *count);
/* How many pairs, of those whose lower-id grain is advanced here, were resolved in clusters
 * so far (each pair of the run counted by one rank). */
long impulses_cluster_pairs(const Impulses *im);

#endif
