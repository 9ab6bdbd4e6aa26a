/* parallel.h: everything sedsim asks of MPI. parallel.c is the only file that includes mpi.h;
 * the physics never sees a communicator. */
#ifndef SEDSIM_PARALLEL_H
#define SEDSIM_PARALLEL_H

#include <stddef.h>

#include "grains.h"

void par_init(int *argc, char ***argv);
void par_finalize(void);
int par_rank(void);
int par_size(void);

/* Share of grains [*lo, *hi) that rank r advances when n grains are split over the ranks. */
void par_share(size_t n, int rank, size_t *lo, size_t *hi);

/* Replicated mode: every rank advanced its share; afterwards every rank holds all grains. */
void par_allgather_state(Grains *g);

/* Waits until every rank is here (its time is the load-imbalance wait). */
void par_barrier(void);

/* The smallest value of v over all ranks. */
long par_min_long(long v);
/* Rank 0's value of v, on every rank. */
int par_bcast_int(int v);
/* Gathers n doubles from every rank to rank 0 (all: n * size values, rank-major; NULL elsewhere). */
void par_gather_doubles(const double *mine, int n, double *all);

/* Ends every rank at once with an exit code (after a message printed by the caller). */
_Noreturn void par_abort(int code);

#endif
